#pragma once

namespace smcsim {

/// One classical fourth-order Runge-Kutta step of x' = f(t, x) from t to t + h.
/// Knows nothing about arms: `State` is any fixed-size vector type with + and scalar *.
/// Global error O(h⁴) for a smooth f; keep discontinuities (e.g. a switching control law)
/// at step boundaries.
template <class State, class Rhs>
State rk4_step(const Rhs& f, double t, const State& x, double h) {
  const double half = 0.5 * h;
  const State k1 = f(t, x);
  const State k2 = f(t + half, State(x + half * k1));
  const State k3 = f(t + half, State(x + half * k2));
  const State k4 = f(t + h, State(x + h * k3));
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

}  // namespace smcsim
