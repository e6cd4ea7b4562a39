#pragma once

namespace smcsim {

/// One classical fourth-order Runge-Kutta step of x' = f(t, x) from t to t + h.
/// Knows nothing about arms: `State` is any fixed-size vector type with + and scalar *.
/// Global error O(h⁴) for a smooth f; keep discontinuities (e.g. a switching control law)
/// at step boundaries.
///
/// Always inlined: out of line, GCC returns every step's state through memory and the
/// caller reloads it, a store-to-load round trip on the simulator's dependency chain at every
/// substep (paper scenario with a shared desired path, min of 1000 runs: 1.20 -> 1.06 ms).
template <class State, class Rhs>
[[gnu::always_inline]] inline State rk4_step(const Rhs& f, double t, const State& x, double h) {
  const double half = 0.5 * h;
  const State k1 = f(t, x);
  const State k2 = f(t + half, State(x + half * k1));
  const State k3 = f(t + half, State(x + half * k2));
  const State k4 = f(t + h, State(x + h * k3));
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

}  // namespace smcsim
