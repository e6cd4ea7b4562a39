#pragma once

namespace smcsim::detail {

/// The usual visitor helper: std::visit(Overloaded{[](const A&) {...}, [](const B&) {...}}, v).
template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
// Explicit, because clang before 17 does not deduce template arguments of aggregates (P1816).
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

}  // namespace smcsim::detail
