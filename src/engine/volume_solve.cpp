// Stage: the implicit volumetric step of the split integrator (README Physics notes 7).
//
// The stiff volumetric energy sum_i V_i U(t_i) (t = tr E or J, see split_stress) is integrated by
// linearly implicit Euler, the rest of the elastic force explicitly (symplectic Euler). The unknown
// is one pressure per particle, as in implicit SPH pressure solvers:
//   v     = v* + dt M^-1 f_vol(sigma),  f_vol,k = V_k (sigma_k q_k + sum_i sigma_i e_ki)
//   sigma = sigma0 + k dt (J v)_i,      (J y)_i = sum_j c_ij . (y_j - y_i)      (t linearised)
// where v* is the velocity after the explicit kick, c_ij = H_i d_ij, e_ij = H_j d_ij, q_i = H_i g_i,
// H_i = (dt/dF)_i B_i and d_ij = V_j grad W_ij (eq. 7). f_vol = -J^T V sigma exactly (the gradient
// of the energy, as in accumulate_elastic_forces), so eliminating v gives the SPD system
//   (V k^-1 + dt^2 V J M^-1 J^T V) sigma = V k^-1 sigma0 + dt V J v*
// solved by Jacobi-preconditioned conjugate gradients. They start from sigma0 (the pressure the
// State implies) plus the increment the last solve added to its own sigma0
// (State::pressure_increment): the pressure changes smoothly between substeps, and on the default
// scene that start needs 4.57 iterations a substep against 5.05 from sigma0. Both are in the State,
// so a resumed run repeats the same iterations. Held particles (clamped, fixed axes, grasped) have
// M^-1 = 0 along their held axes in the system, and the particles an instrument pushed in the last
// substep (State::tool_contact) along its normal: they move with the instrument there. Every
// sum is gathered, and the dot products are summed over fixed blocks in a fixed order: the same
// bits for any thread count.
//
// Passes over the particles are what a tick costs, so the solve makes few: the force pass already
// summed the start's f_vol, the applied force f_vol(sigma) = f_vol(start) + sum of alpha f_vol(p) is
// summed inside the iterations' own passes, an iteration's step and next direction are one pass
// (the residual's new norm comes from sums of the pass before), and with
// SplitPasses::kKickSolveDrift the explicit kick and the drift ride in the first and last passes.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <utility>

#include "lapsph/engine/elastic.h"

namespace lapsph {
namespace {

constexpr std::int64_t kBlock = 128;  // particles per reduction block (fixed: the sums' order)

// K sums over particles of fn(i, sums), blockwise in a fixed order whatever the thread count: fn
// adds particle i's terms into sums[0..K)
template <int K, class Fn>
std::array<double, K> blocked_sums(ThreadPool& pool, std::int64_t n, std::vector<double>& partial, Fn&& fn,
                                   std::int64_t grain_particles = ThreadPool::kHeavyGrain) {
  const std::int64_t blocks = (n + kBlock - 1) / kBlock;
  partial.assign(static_cast<std::size_t>(blocks * K), 0.0);
  pool.parallel_for(blocks, [&](std::int64_t b0, std::int64_t b1) {
    for (std::int64_t b = b0; b < b1; ++b) {
      double sums[K] = {};
      for (std::int64_t i = b * kBlock, end = std::min(n, (b + 1) * kBlock); i < end; ++i) fn(i, sums);
      for (int k = 0; k < K; ++k) partial[static_cast<std::size_t>(b * K + k)] = sums[k];
    }
  }, std::max<std::int64_t>(1, grain_particles / kBlock));
  std::array<double, K> total{};
  for (std::int64_t b = 0; b < blocks; ++b)
    for (int k = 0; k < K; ++k) total[static_cast<std::size_t>(k)] += partial[static_cast<std::size_t>(b * K + k)];
  return total;
}

// The two neighbour sums of a CG iteration, two pairs to an eight-float vector (GCC/Clang vector
// extensions: one AVX register, or two SSE ones). A pair's c_ij and e_ij are four floats with a zero
// fourth lane, stored one after the other, so two pairs are one 32-byte load.
using Lanes4 = float __attribute__((vector_size(16)));
using Lanes8 = float __attribute__((vector_size(32)));

Lanes4 load4(const Vec4f& x) {
  Lanes4 v;
  std::memcpy(&v, x.data(), 16);
  return v;
}
// two pairs' four floats side by side (in registers: through memory, the 32-byte load would wait)
Lanes8 join(Lanes4 lo, Lanes4 hi) { return __builtin_shufflevector(lo, hi, 0, 1, 2, 3, 4, 5, 6, 7); }
Lanes8 load8(const Vec4f* x) {  // two consecutive pairs: one 32-byte load
  Lanes8 v;
  std::memcpy(&v, x->data(), 32);
  return v;
}
// the eight lanes' sum: the two pairs' halves first, then their x, y, z (and zero) lanes
double sum8(Lanes8 acc) {
  const Lanes4 sum = __builtin_shufflevector(acc, acc, 0, 1, 2, 3) + __builtin_shufflevector(acc, acc, 4, 5, 6, 7);
  return static_cast<double>((sum[0] + sum[1]) + (sum[2] + sum[3]));
}

// (J y)_i = sum_j c_ij . (y_j - y_i) in float, four pairs an iteration in two sums (the padded
// lists: whole groups of four, the padding's pairs zero)
double divergence8(const std::int32_t* nb, const std::int32_t* neighbor, const Vec4f* c, const Vec4f* y, std::int64_t i) {
  const Lanes4 yi4 = load4(y[i]);
  const Lanes8 yi = join(yi4, yi4);
  Lanes8 acc0 = {}, acc1 = {};
  for (std::int32_t a = nb[i], end = nb[i + 1]; a < end; a += 4) {
    const Lanes8 y0 = join(load4(y[neighbor[a]]), load4(y[neighbor[a + 1]]));
    const Lanes8 y1 = join(load4(y[neighbor[a + 2]]), load4(y[neighbor[a + 3]]));
    acc0 += load8(c + a) * (y0 - yi);
    acc1 += load8(c + a + 2) * (y1 - yi);
  }
  return sum8(acc0 + acc1);
}

// (J y)_i and (J u)_i in one pass over i's pairs (the solve's start: its residual and its right-hand
// side), each summed in divergence8's order (GCC may still contract the multiply-adds otherwise than
// in two calls, so the bits can differ from theirs in the last place)
std::pair<double, double> divergence8_two(const std::int32_t* nb, const std::int32_t* neighbor, const Vec4f* c, const Vec4f* y, const Vec4f* u,
                                          std::int64_t i) {
  const Lanes4 yi4 = load4(y[i]), ui4 = load4(u[i]);
  const Lanes8 yi = join(yi4, yi4), ui = join(ui4, ui4);
  Lanes8 y_acc0 = {}, y_acc1 = {}, u_acc0 = {}, u_acc1 = {};
  for (std::int32_t a = nb[i], end = nb[i + 1]; a < end; a += 4) {
    const std::int32_t j0 = neighbor[a], j1 = neighbor[a + 1], j2 = neighbor[a + 2], j3 = neighbor[a + 3];
    const Lanes8 c0 = load8(c + a), c1 = load8(c + a + 2);
    y_acc0 += c0 * (join(load4(y[j0]), load4(y[j1])) - yi);
    y_acc1 += c1 * (join(load4(y[j2]), load4(y[j3])) - yi);
    u_acc0 += c0 * (join(load4(u[j0]), load4(u[j1])) - ui);
    u_acc1 += c1 * (join(load4(u[j2]), load4(u[j3])) - ui);
  }
  return {sum8(y_acc0 + y_acc1), sum8(u_acc0 + u_acc1)};
}

// sum_j p_j e_kj over k's neighbours in float (the search direction's force without V_k and q_k)
Vec4f gather8(const std::int32_t* nb, const std::int32_t* neighbor, const Vec4f* e, const float* p, std::int64_t k) {
  Lanes8 acc0 = {}, acc1 = {};
  for (std::int32_t a = nb[k], end = nb[k + 1]; a < end; a += 4) {
    const float p0 = p[neighbor[a]], p1 = p[neighbor[a + 1]], p2 = p[neighbor[a + 2]], p3 = p[neighbor[a + 3]];
    acc0 += load8(e + a) * Lanes8{p0, p0, p0, p0, p1, p1, p1, p1};
    acc1 += load8(e + a + 2) * Lanes8{p2, p2, p2, p2, p3, p3, p3, p3};
  }
  const Lanes8 acc = acc0 + acc1;
  const Lanes4 sum = __builtin_shufflevector(acc, acc, 0, 1, 2, 3) + __builtin_shufflevector(acc, acc, 4, 5, 6, 7);
  return Vec4f(sum[0], sum[1], sum[2], sum[3]);
}

template <class Fn>
void for_particles(ThreadPool& pool, std::int64_t n, Fn&& fn) {
  pool.parallel_for(n, [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) fn(i);
  }, ThreadPool::kHeavyGrain);
}

}  // namespace

void solve_volumetric(const Model& m, double dt, State& s, Scratch& w, ThreadPool& pool, SplitPasses passes) {
  if (!m.elastic.enabled) return;
  const bool fused = passes == SplitPasses::kKickSolveDrift;
  const ElasticModel& e = m.elastic;
  VolumeSolveScratch& v = w.volume;
  const std::int64_t n = m.particle_count();

  // M^-1 f of a volumetric force f, held along held axes, and along the instrument's normal where it
  // pushes: M^-1 (I - n n^T) f
  auto held_velocity = [&](const Vec4& f, std::int64_t k) {
    const Vec4 y = v.inverse_mass[k].cwiseProduct(f);
    const Vec4& nk = v.normal[k];
    return (nk.array() == 0.0).all() ? y : Vec4(y - y.dot(nk) * nk);
  };
  // (J y)_i in float: the rounding (1e-7 of the velocities) is far below the solve's tolerance, and a
  // pair reads half the bytes
  auto divergence = [&](const std::vector<Vec4f>& y, std::int64_t i) {
    return divergence8(v.padded_begin.data(), v.padded_neighbor.data(), v.c.data(), y.data(), i);
  };
  // the velocity after the kick; a particle the instrument pushed moves with the instrument along its
  // normal: as the contact left it, not as the explicit kick would take it into the instrument
  auto kicked_velocity = [&](std::int64_t k) {
    Vec4 u;
    u << s.velocity[k], 0.0;
    const Vec4& nk = v.normal[k];
    if (!nk.isZero()) u -= ((dt * m.inverse_mass[k]) * w.force[k]).dot(nk.head<3>()) * nk;
    return u;
  };

  // from the start sigma_s (sigma0, the pressure the State implies, plus the State's last increment):
  // y = v* + dt M^-1 f_vol(sigma_s) (the force pass summed f_vol(sigma_s)), and the Jacobi diagonal
  for_particles(pool, n, [&](std::int64_t k) {
    if (fused) s.velocity[k] += (dt * m.inverse_mass[k]) * w.force[k];  // the explicit kick
    v.sigma[k] = v.start_pressure[k];
    v.compliance[k] = e.volume[k] / v.tangent[k];
    v.inverse_diagonal[k] = 1.0 / (v.compliance[k] + dt * dt * v.diagonal_mass[k]);
    const Vec4 u = kicked_velocity(k);
    v.velocity[k] = u.cast<float>();
    v.y[k] = (u + dt * held_velocity(v.start_force[k], k)).cast<float>();
    v.force_change[k].setZero();
  });
  // r = b - A sigma_s = V k^-1 (sigma0 - sigma_s) + dt V J y, b = V k^-1 sigma0 + dt V J v*
  const auto [rz_start, bz] = blocked_sums<2>(pool, n, v.partial, [&](std::int64_t i, double* sums) {
    const double Vi = e.volume[i];
    const auto [div_y, div_velocity] =
        divergence8_two(v.padded_begin.data(), v.padded_neighbor.data(), v.c.data(), v.y.data(), v.velocity.data(), i);
    const double r = v.compliance[i] * (v.pressure[i] - v.start_pressure[i]) + dt * Vi * div_y;
    const double b = v.compliance[i] * v.pressure[i] + dt * Vi * div_velocity;
    v.r[i] = r;
    v.z[i] = r * v.inverse_diagonal[i];
    v.p[i] = v.z[i];
    v.p_f[i] = static_cast<float>(v.p[i]);
    sums[0] += r * v.z[i];
    sums[1] += b * b * v.inverse_diagonal[i];
  });
  double rz = rz_start;

  // no closer than the float operator resolves: past about 1e-12 the residual that the recurrence
  // tracks is rounding, and steps taken on it can run away (measured: from 1e-12 to 1e+36 in 12)
  const double tolerance = std::max(m.implicit_tolerance, kFinestTolerance);
  const double tol2 = tolerance * tolerance;
  int it = 0;
  // f_vol is linear in sigma: f_vol(sigma) = f_vol(sigma_s) + sum over the steps of alpha f_vol(p).
  // Each step's f_vol(p) is summed into force_change by the next gather pass, as it overwrites
  // it, and the last one by the final pass: no pass of its own.
  double pending_alpha = 0.0;
  for (; it < m.implicit_max_iterations && rz > tol2 * bz; ++it) {
    const double add_alpha = pending_alpha;
    const float add_alpha_f = static_cast<float>(add_alpha);
    pending_alpha = 0.0;
    for_particles(pool, n, [&](std::int64_t k) {  // M^-1 f_vol(p) in float, held along held axes
      if (add_alpha != 0.0) v.force_change[k] += add_alpha_f * v.direction_force[k];
      const Vec4f f = v.p_f[k] * v.q_f[k] + gather8(v.padded_begin.data(), v.padded_neighbor.data(), v.e.data(), v.p_f.data(), k);
      v.direction_force[k] = f;
      v.direction_velocity[k] = v.volume_inverse_mass_f[k].cwiseProduct(f);
    });
    for (const std::int32_t k : v.pushed) {  // ... and along the instrument's normal: (I - n n^T)
      const Vec4f nk = v.normal[k].cast<float>();
      v.direction_velocity[k] -= v.direction_velocity[k].dot(nk) * nk;
    }
    // A p, and with p.Ap the two sums that give the next r.z without a pass of their own:
    // r' = r - alpha A p, z' = D^-1 r', so r'.z' = r.z - 2 alpha r.D^-1 Ap + alpha^2 Ap.D^-1 Ap
    const auto [pAp, rAp, ApAp] = blocked_sums<3>(pool, n, v.partial, [&](std::int64_t i, double* sums) {
      const double Vi = e.volume[i];
      const double Ap = v.compliance[i] * v.p[i] - dt * dt * Vi * divergence(v.direction_velocity, i);
      v.Ap[i] = Ap;
      const double DAp = Ap * v.inverse_diagonal[i];
      sums[0] += v.p[i] * Ap;
      sums[1] += v.r[i] * DAp;
      sums[2] += Ap * DAp;
    });
    if (!(pAp > 0.0)) break;  // converged to rounding (or a broken state, which the check reports)
    const double alpha = rz / pAp;
    pending_alpha = alpha;
    // (rounding can take the difference below zero only once the residual is at rounding: converged)
    const double rz_next = std::max(0.0, rz - 2.0 * alpha * rAp + alpha * alpha * ApAp);
    const double beta = rz_next / rz;
    rz = rz_next;
    // the step and the next direction in one pass
    for_particles(pool, n, [&](std::int64_t i) {
      v.sigma[i] += alpha * v.p[i];
      v.r[i] -= alpha * v.Ap[i];
      v.z[i] = v.r[i] * v.inverse_diagonal[i];
      v.p[i] = v.z[i] + beta * v.p[i];
      v.p_f[i] = static_cast<float>(v.p[i]);
    });
  }
  v.iterations_last_tick += it;
  v.iterations_total += it;
  v.max_iterations = std::max(v.max_iterations, it);
  if (rz > tol2 * bz) ++v.unconverged;

  // v = v* + dt M^-1 f_vol(sigma), with the true inverse mass: a particle the solve held (grasped, or
  // pushed by an instrument) takes its pressure force too, so the impulse with which the grasp or the
  // contact then holds it, the instrument's reaction, includes it (constraints zero the fixed axes)
  s.pressure_increment.resize(static_cast<std::size_t>(n), 0.0);
  for_particles(pool, n, [&](std::int64_t k) {
    Vec4 change = v.force_change[k].cast<double>();
    if (pending_alpha != 0.0) change += pending_alpha * v.direction_force[k].cast<double>();
    v.solved_force[k] = v.start_force[k] + e.volume[k] * change;
    s.velocity[k] += (dt * m.inverse_mass[k]) * v.solved_force[k].head<3>();
    if (fused) s.position[k] += dt * s.velocity[k];  // the drift
    s.pressure_increment[k] = v.sigma[k] - v.pressure[k];  // the next solve's start
  });
}

void init_volumetric(const Model& m, Scratch& w) {
  VolumeSolveScratch& v = w.volume;
  const std::int32_t n = m.particle_count();
  const ElasticModel& e = m.elastic;
  v.padded_begin.assign(static_cast<std::size_t>(n) + 1, 0);
  v.padded_neighbor.clear();
  for (std::int32_t i = 0; i < n; ++i) {
    v.padded_neighbor.insert(v.padded_neighbor.end(), e.neighbor.begin() + e.neighbor_begin[i], e.neighbor.begin() + e.neighbor_begin[i + 1]);
    while (v.padded_neighbor.size() % 4 != 0) v.padded_neighbor.push_back(i);
    v.padded_begin[static_cast<std::size_t>(i) + 1] = static_cast<std::int32_t>(v.padded_neighbor.size());
  }
  v.c.assign(v.padded_neighbor.size(), Vec4f::Zero());  // the padding's stay zero
  v.e.assign(v.padded_neighbor.size(), Vec4f::Zero());
  v.model_inverse_mass.assign(static_cast<std::size_t>(n), Vec4::Zero());
  v.model_volume_inverse_mass_f.assign(static_cast<std::size_t>(n), Vec4f::Zero());
  for (std::int32_t i = 0; i < n; ++i) {
    const double minv = m.inverse_mass[i];
    Vec4 mi(minv, minv, minv, 0.0);
    for (int a = 0; a < 3; ++a)
      if (m.fixed_axes[i] & (1u << a)) mi[a] = 0.0;
    v.model_inverse_mass[i] = mi;
    v.model_volume_inverse_mass_f[i] = (m.elastic.volume[i] * mi).cast<float>();
  }
  v.inverse_mass = v.model_inverse_mass;
  v.volume_inverse_mass_f = v.model_volume_inverse_mass_f;
  v.normal.assign(static_cast<std::size_t>(n), Vec4::Zero());
  v.changed.clear();
}

void prepare_volumetric(const Model& m, const State& s, Scratch& w) {
  if (!m.elastic.enabled) return;
  VolumeSolveScratch& v = w.volume;
  // back to the model's entries where the last call held a particle otherwise
  for (const std::int32_t j : v.changed) {
    v.inverse_mass[j] = v.model_inverse_mass[j];
    v.volume_inverse_mass_f[j] = v.model_volume_inverse_mass_f[j];
    v.normal[j].setZero();
  }
  v.changed.clear();
  for (const GraspedParticle& g : s.grasped) v.inverse_mass[g.particle] = Vec4::Zero(), v.changed.push_back(g.particle);
  for (std::size_t c = 0; c < s.tool_contact.size(); ++c) {
    const std::int32_t j = s.tool_contact[c];
    if (m.fixed_axes[j] || v.inverse_mass[j].isZero()) {
      v.inverse_mass[j] = Vec4::Zero();  // held already (or along an axis as well: held whole)
    } else {
      v.normal[j] << s.tool_contact_normal[c], 0.0;
    }
    v.changed.push_back(j);
  }
  std::sort(v.changed.begin(), v.changed.end());
  v.changed.erase(std::unique(v.changed.begin(), v.changed.end()), v.changed.end());
  v.pushed.clear();
  for (const std::int32_t j : v.changed) {
    v.volume_inverse_mass_f[j] = (m.elastic.volume[j] * v.inverse_mass[j]).cast<float>();
    if (!v.normal[j].isZero()) v.pushed.push_back(j);
  }
}

}  // namespace lapsph
