#pragma once

namespace smcsim::detail {

/// The usual visitor helper: std::visit(Overloaded{[](const A&) {...}, [](const B&) {...}}, v).
template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};

}  // namespace smcsim::detail
