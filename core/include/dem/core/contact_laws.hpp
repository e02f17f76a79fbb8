// The closed list of contact laws the engine compiles, and the one place where a scene's runtime
// choice (SimParams::contact_law, rolling on or off) becomes a kernels::ContactLaw type: the step's
// variant table (core/src/simulation.cpp) and visit_contact_law are both generated from this list.
#pragma once
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>
#include "dem/kernels/contact_models.hpp"

namespace dem::core {

/// The contact model of a scene; its value is the model's index in ContactModels.
enum class ContactLawKind : std::uint8_t { linear = 0, hertz_mindlin = 1 };

template <class... M> struct ModelList { static constexpr std::size_t size = sizeof...(M); };
/// The compiled contact models, in ContactLawKind order (each with and without rolling resistance).
using ContactModels = ModelList<kernels::LinearSpring, kernels::HertzMindlin>;

namespace detail {
template <std::size_t I, class L> struct model_at;
template <std::size_t I, class M0, class... M> struct model_at<I, ModelList<M0, M...>>
    : model_at<I - 1, ModelList<M...>> {};
template <class M0, class... M> struct model_at<0, ModelList<M0, M...>> { using type = M0; };
}  // namespace detail

/// The ContactLaw of model I of ContactModels, with or without rolling resistance.
template <std::size_t I, bool Rolling> using contact_law_t =
    kernels::ContactLaw<typename detail::model_at<I, ContactModels>::type,
                        std::conditional_t<Rolling, kernels::RollingResistance, kernels::NoRolling>>;

/// The name of a model ("linear", "hertz_mindlin"), or "?" for a value outside the list.
inline const char* contact_law_name(ContactLawKind kind) noexcept {
  const char* out = "?";
  [&]<std::size_t... I>(std::index_sequence<I...>) {
    ((static_cast<std::size_t>(kind) == I ? (out = contact_law_t<I, false>::model_type::name, true) : false) || ...);
  }
  (std::make_index_sequence<ContactModels::size>{});
  return out;
}

/// Calls f.template operator()<Law>() with the ContactLaw of (kind, rolling); nothing for a kind
/// outside the list (SimParams validation refuses it). For the set-up and diagnostic paths (pair
/// constants, timestep estimates); the step itself takes its variant from a table of the same list.
template <class F> void visit_contact_law(ContactLawKind kind, bool rolling, F&& f) {
  const auto idx = static_cast<std::size_t>(kind);
  [&]<std::size_t... I>(std::index_sequence<I...>) {
    ((idx == I
      ? (rolling ? f.template operator()<contact_law_t<I, true>>() : f.template operator()<contact_law_t<I, false>>()),
      true : false) ||
     ...);
  }
  (std::make_index_sequence<ContactModels::size>{});
}

}  // namespace dem::core
