// Servo-controlled platen (docs/model.md §4.9): v = G (sigma_target - sigma_meas),
// G = alpha_s A_ref / (sum K_n dt), |v| <= v_max.
//
// Timing in this engine: Simulation::step() evaluates the wall forces at the wall's position and
// *then* moves the wall (phase move_walls). A loop that reads wall_props(w).force after step() and
// sets the velocity for the next step therefore acts on a force that is one wall move old: on a
// stiff packing the stress error obeys e_{k+1} = e_k - alpha_s e_{k-1}, which oscillates for any
// alpha_s > 1/4 (alpha_s = 0.5: 25 % overshoot). servo_stress_at_wall() removes the lag by adding the
// stress of the move already made (exact for linear contacts on a rigid packing); with it the error
// obeys e_{k+1} = (1 - alpha_s) e_k as in PFC (monotone for alpha_s < 1, alternating for 1 < alpha_s < 2,
// divergent above 2). ServoPlaten does both.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstddef>
#include "dem/core/simulation.hpp"

namespace dem::core {

struct ServoParams {
  Real gain_factor = 0.5;  ///< alpha_s (PFC recommends < 1)
  Real v_max = 0.1;        ///< velocity clamp [m/s], > 0
  /// Sum of K_n [N/m] used when the wall has no contacts (expected contacts x ball kn); must be > 0.
  Real fallback_k = 0;
  /// Floor of the stiffness in the gain [N/m] (0: none): G uses max(sum K_n, min_k), which keeps the
  /// gain bounded while a loose packing has only a few contacts on the platen (sample generation).
  Real min_k = 0;
};

/// Returns the wall velocity along the wall's inward normal (positive = toward the sample, i.e.
/// compressing) [m/s]: v = G (sigma_target - sigma_meas), G = alpha_s a_ref / (sum_kn dt), clamped to
/// [-v_max, v_max]. sum_kn <= 0 (no contacts) uses p.fallback_k. Stresses [Pa], compression positive;
/// a_ref [m^2]; sum_kn [N/m]; dt [s]. Throws InvalidInput on a non-positive a_ref, dt, v_max, or on
/// sum_kn <= 0 with fallback_k <= 0; NumericalError on a non-finite result.
inline Real servo_velocity(Real sigma_target, Real sigma_meas, Real a_ref, Real sum_kn, Real dt, const ServoParams& p) {
  if (!(a_ref > 0) || !(dt > 0) || !(p.v_max > 0) || !(p.gain_factor > 0))
    throw InvalidInput("servo_velocity: a_ref, dt, v_max and gain_factor must be > 0");
  const Real k = std::max(sum_kn > 0 ? sum_kn : p.fallback_k, p.min_k);
  if (!(k > 0)) throw InvalidInput("servo_velocity: the wall has no contacts and ServoParams::fallback_k, min_k <= 0");
  const Real v = p.gain_factor * a_ref * (sigma_target - sigma_meas) / (k * dt);
  // A non-finite stress or stiffness is numerical trouble, not bad input (exit code 3, not 2).
  if (!std::isfinite(v))
    throw NumericalError("servo_velocity: non-finite platen velocity (a NaN or infinite wall stress)");
  return std::clamp(v, -p.v_max, p.v_max);
}

/// Stress at the wall's current position [Pa]: sigma_meas (from the force of the last force
/// evaluation) plus the stress of the move made since, sum_kn v_applied dt / a_ref, where v_applied
/// is the inward velocity the wall had during that step and sum_kn the actual contact stiffness
/// (0 without contacts: nothing to add). See the header comment.
inline Real servo_stress_at_wall(Real sigma_meas, Real v_applied, Real sum_kn, Real dt, Real a_ref) noexcept {
  return sigma_meas + (sum_kn > 0 ? sum_kn * v_applied * dt / a_ref : Real(0));
}

/// Compressive stress on a plane or disc wall [Pa]: -F_wall . n / a_ref, with n the wall normal
/// (pointing to the ball side, i.e. into the sample) and F_wall the force of the balls on the wall.
inline Real wall_normal_stress(const Simulation& sim, std::size_t w, Real a_ref) {
  const auto& g = sim.wall(w);
  const auto& f = sim.wall_props(w).force;
  return -(f[0] * g.nx + f[1] * g.ny + f[2] * g.nz) / a_ref;
}

/// A servo-controlled plane/disc wall, the one servo of the code (sample generation, confinement
/// and hold): call update() once after every Simulation::step() (and once before the first). It reads
/// the wall stress, compensates the one-step lag (optional), and sets the wall velocity along its
/// inward normal for the next step. `v_inward` is the velocity of the move already made (a resumed
/// run passes the one it saved; velocity() gives it back).
class ServoPlaten {
 public:
  ServoPlaten(std::size_t wall, ServoParams p, bool compensate_lag = true, Real v_inward = 0)
      : wall_(wall), p_(p), compensate_(compensate_lag), v_(v_inward) {}
  /// Returns the measured stress (before lag compensation) [Pa].
  Real update(Simulation& sim, Real sigma_target, Real a_ref) {
    const WallProps& wp = sim.wall_props(wall_);
    const Real dt = sim.params().dt;
    const Real sigma = wall_normal_stress(sim, wall_, a_ref);
    const Real sigma_now = compensate_ ? servo_stress_at_wall(sigma, v_, wp.sum_k_n, dt, a_ref) : sigma;
    v_ = servo_velocity(sigma_target, sigma_now, a_ref, wp.sum_k_n, dt, p_);
    const auto& g = sim.wall(wall_);
    sim.set_wall_velocity(wall_, {v_ * g.nx, v_ * g.ny, v_ * g.nz});
    return sigma;
  }
  /// Inward velocity set by the last update() [m/s].
  Real velocity() const noexcept { return v_; }
  void stop(Simulation& sim) {
    v_ = 0;
    sim.set_wall_velocity(wall_, {0, 0, 0});
  }

 private:
  std::size_t wall_;
  ServoParams p_;
  bool compensate_;
  Real v_ = 0;
};

}  // namespace dem::core
