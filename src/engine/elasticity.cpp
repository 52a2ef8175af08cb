// Stage: SPH elastic forces, total-Lagrangian (paper Sec. 3.1, eqs. 3-10), in gather form: each
// particle sums over its own neighbours and writes only its own entries, in a fixed order, so the
// result is the same bits for any thread count and needs no atomics.
//
// The neighbour loops are the cost of a tick. Vectors and columns are padded to four doubles (one
// AVX register), so a pair's 3x3 work is three multiply-adds, and each loop keeps two independent
// sums (even and odd pairs) so that consecutive adds do not wait on each other.
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <type_traits>

#include "lapsph/engine/elastic.h"

namespace lapsph {
namespace {

constexpr double kAbsurdStrain = 100.0;  // |eps| beyond this is a blow-up, not tissue

// G_i = sum_j (u_j - u_i) d_ij^T, with d_ij = V_j grad W_ij (eq. 4 before the correction), padded
Mat43 displacement_gradient(const ElasticModel& e, const std::vector<Vec4>& u, std::int64_t i) {
  const Vec4 ui = u[i];
  Mat43 G0 = Mat43::Zero(), G1 = Mat43::Zero();
  std::int32_t a = e.neighbor_begin[i];
  const std::int32_t end = e.neighbor_begin[i + 1];
  for (; a + 1 < end; a += 2) {
    const Vec4 d0 = u[e.neighbor[a]] - ui, d1 = u[e.neighbor[a + 1]] - ui;
    const Vec3 &g0 = e.vgrad[a], &g1 = e.vgrad[a + 1];
    G0.col(0) += d0 * g0.x(), G0.col(1) += d0 * g0.y(), G0.col(2) += d0 * g0.z();
    G1.col(0) += d1 * g1.x(), G1.col(1) += d1 * g1.y(), G1.col(2) += d1 * g1.z();
  }
  if (a < end) {
    const Vec4 d0 = u[e.neighbor[a]] - ui;
    const Vec3& g0 = e.vgrad[a];
    G0.col(0) += d0 * g0.x(), G0.col(1) += d0 * g0.y(), G0.col(2) += d0 * g0.z();
  }
  return G0 + G1;
}

[[gnu::always_inline]] inline Mat43 padded(const Mat3& M) {
  Mat43 out;
  out.topRows<3>() = M;
  out.row(3).setZero();
  return out;
}

// sum_j M_j d'_ij over i's neighbours, M padded (P B for the force), d' the force's coefficients
Vec4 gather_products(const ElasticModel& e, const Vec3* force_coefficient, const std::vector<Mat43>& M, std::int64_t i) {
  Vec4 fx = Vec4::Zero(), fy = Vec4::Zero(), fz = Vec4::Zero();
  for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) {
    const Mat43& Mj = M[e.neighbor[a]];
    const Vec3& d = force_coefficient[a];
    fx += Mj.col(0) * d.x(), fy += Mj.col(1) * d.y(), fz += Mj.col(2) * d.z();
  }
  return fx + fy + fz;
}

// Second-order quadrature (README Physics notes 11). A particle's energy V_i W(E_i) is the midpoint
// rule over its cell; with the strain's gradient over the cell the rule is exact for a strain that
// varies linearly there: V_i (W(E_i) + c_i sum_d dE_d : C0 : dE_d), c_i = dx_i^2 / 24, with
// dE_d = sym(F^T G_d), G_d = dF/dX_d from the quadratic fit and C0 the body's rest moduli. Its
// derivative adds 2 c_i sum_d G_d T_d (T_d = C0 : dE_d) to the first Piola stress, paired with dF,
// and Q_d = 2 V_i c_i F T_d, paired with dG_d (strain_gradient_forces).
Mat3 strain_gradient_stress(const Model& m, Scratch& w, const Mat3& F, std::int64_t i) {
  const ElasticModel& e = m.elastic;
  const Vec3 ui = w.displacement[i].head<3>();
  Mat3 G[3] = {Mat3::Zero(), Mat3::Zero(), Mat3::Zero()};
  for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) {
    const Vec3 du = w.displacement[e.neighbor[a]].head<3>() - ui;
    const Mat3& H = e.hessian[a];
    for (int d = 0; d < 3; ++d) G[d].noalias() += du * H.col(d).transpose();
  }
  const auto body = static_cast<std::size_t>(m.body_of[i]);
  const double lambda = e.quadrature_lambda[body], mu = e.quadrature_mu[body], c = e.quadrature_weight[i];
  Mat3 extra = Mat3::Zero();
  double energy = 0.0;
  for (int d = 0; d < 3; ++d) {
    const Mat3 FtG = F.transpose() * G[d];
    const Mat3 dE = 0.5 * (FtG + FtG.transpose());
    const Mat3 T = lambda * dE.trace() * Mat3::Identity() + 2.0 * mu * dE;
    extra += G[d] * T;
    energy += (dE.array() * T.array()).sum();
    w.quadrature_q[3 * i + d] = (2.0 * e.volume[i] * c) * (F * T);
  }
  w.quadrature_energy[i] = e.volume[i] * c * energy;
  return 2.0 * c * extra;
}

// f_k = sum_d Q_k,d sum_j h_kj,d - sum_{i: k in N(i)} sum_d Q_i,d h_ik,d (gathered through the
// reverse coefficients; -dE/dx of the cell terms' dG part)
void strain_gradient_forces(const Model& m, Scratch& w, ThreadPool& pool) {
  const ElasticModel& e = m.elastic;
  pool.parallel_for(m.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t k = begin; k < end; ++k) {
      const Mat3& S = e.hessian_sum[k];
      Vec3 f = w.quadrature_q[3 * k] * S.col(0) + w.quadrature_q[3 * k + 1] * S.col(1) + w.quadrature_q[3 * k + 2] * S.col(2);
      for (std::int32_t a = e.neighbor_begin[k]; a < e.neighbor_begin[k + 1]; ++a) {
        const std::int64_t i = e.neighbor[a];
        const Mat3& R = e.hessian_reverse[a];
        f -= w.quadrature_q[3 * i] * R.col(0) + w.quadrature_q[3 * i + 1] * R.col(1) + w.quadrature_q[3 * i + 2] * R.col(2);
      }
      w.force[k] += f;
    }
  }, ThreadPool::kHeavyGrain);
}

}  // namespace

void accumulate_elastic_forces(const Model& m, const State& s, Scratch& w, ThreadPool& pool) {
  const ElasticModel& e = m.elastic;
  const StrainMeasure measure = e.settings.strain;

  // pass 0: displacements u = x - X (read 27 times each by pass 1; split like pass 1, although it
  // is light: see integrate.cpp)
  pool.parallel_for(m.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) w.displacement[i] << s.position[i] - m.rest_position[i], 0.0;
  }, ThreadPool::kHeavyGrain);

  // pass 1: deformation gradient (eq. 4), strain (eq. 5), stress (eqs. 3, 8-10) per particle. The
  // split integrator takes the volumetric part out of P here (README Physics notes 7) and keeps
  // what its implicit solve needs: the pressure, its tangent and H = (dt/dF) B.
  const bool split = m.integrator == IntegratorKind::kSplit;
  // the solve's start: sigma0 plus the last solve's increment (State::pressure_increment)
  const double* increment = split && s.pressure_increment.size() == s.position.size() ? s.pressure_increment.data() : nullptr;
  const bool quadrature = !e.hessian.empty();
  // Rigid held tissue (InstrumentModel::held_tissue_rigid): a grasped particle moves rigidly with
  // the jaws, so its F is the one it had when they took hold, turned with them, whatever its free
  // neighbours do (from them, at the grasp's rim, the sum of eq. 4 reads the free tissue drawn past
  // the jaws, and can invert). Its strain energy is then constant, so it exerts no elastic force:
  // its stress and its volumetric coupling are taken out of the force pass (a Dirichlet particle).
  // The free tissue's own F still reads the held particles' positions.
  // (the jaws' rotations: step_tick sets them at the tick's start, follow_grasps after each substep)
  for (const GraspedParticle& g : s.grasped) {
    if (!m.instruments[static_cast<std::size_t>(g.tool)].held_tissue_rigid) continue;
    w.is_held[static_cast<std::size_t>(g.particle)] = 1;
    w.held_deformation[static_cast<std::size_t>(g.particle)] = w.contact.grasp_rotation[static_cast<std::size_t>(g.tool)] * g.deformation;
  }
  const bool inverted_is_fatal = !(e.settings.inversion_clamp > 0.0);
  const auto law_of = [&](std::int64_t i) -> const MaterialLaw& {
    return e.laws[static_cast<std::size_t>(e.material_of_body[static_cast<std::size_t>(m.body_of[i])])];
  };
  // The organ_paper law with Green's strain, split, takes its stress in lanes of eight particles
  // (organ_paper_split_lanes); a particle that the clamp may change, and any other law, the path below.
  const bool lanes_path = split && measure == StrainMeasure::kGreen;
  // the per-particle path: everything from F on
  auto finish_particle = [&](std::int64_t i, const Mat43& F4, bool held) {
    const Mat3& B = e.correction[i];
    const Mat3 F = F4.topRows<3>();
    const Mat3 C = F.transpose() * F;  // formed once: the law, the step's modulus and the check read it
    const MaterialLaw& law = law_of(i);
    // near or past inversion: the law at the clamped stretches plus the linear continuation
    double modulus = 0.0;
    Mat43 P;
    if (split) {
      const SplitStress sp = split_stress(law, F, C, measure);
      const Mat3 gradient = volume_measure_gradient(volume_measure(law), F);
      const ClampedDeformation clamped = clamp_deformation(F, e.settings.inversion_clamp, law.rest_wave_modulus());
      if (!clamped.clamped) {
        P = F4 * sp.rest;
        modulus = sp.rest_wave_modulus;
      } else {  // the explicit part is what the implicit pressure leaves of the clamped stress
        P = padded(clamped.F * second_piola_stress(law, clamped.F, measure, &modulus) + clamped.extra_piola - sp.pressure * gradient);
        modulus = std::max(modulus, law.rest_wave_modulus());
      }
      w.volume.pressure[i] = sp.pressure;
      w.volume.start_pressure[i] = sp.pressure + (increment ? increment[i] : 0.0);
      w.volume.tangent[i] = sp.tangent;
      w.volume.gradient[i] = held ? Mat43::Zero() : padded(gradient * B);
    } else {
      P = padded(first_piola_stress(law, F, C, measure, e.settings.inversion_clamp, &modulus));
    }
    if (quadrature && !held) P.topRows<3>() += strain_gradient_stress(m, w, F, i);
    if (quadrature && held) {  // nor do its cell terms act
      for (int d = 0; d < 3; ++d) w.quadrature_q[3 * i + d].setZero();
      w.quadrature_energy[i] = 0.0;
    }
    w.deformation[i] = F;
    w.piola_b[i] = held ? Mat43::Zero() : Mat43(P * B);
    w.wave_modulus[i] = held ? 0.0 : modulus;  // a rigid held particle takes no step of its own, and pushes nothing
    w.bad[i] = !(P.allFinite() && (F.determinant() > 0.0 || !inverted_is_fatal) && (0.5 * (C - Mat3::Identity())).squaredNorm() < kAbsurdStrain * kAbsurdStrain);
  };
  // the lanes' results for particle i (lane k): what finish_particle writes, for an F it leaves as it is
  auto finish_lane = [&](std::int64_t i, const Mat43& F4, const PaperSplitLanes& x, int k) {
    const Mat3& B = e.correction[i];
    Mat43 P;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) P(r, c) = x.P[3 * r + c][k];
    P.row(3).setZero();
    const double pressure = x.pressure[k];
    w.volume.pressure[i] = pressure;
    w.volume.start_pressure[i] = pressure + (increment ? increment[i] : 0.0);
    w.volume.tangent[i] = x.tangent[k];
    w.volume.gradient[i] = F4 * B;  // dt/dF = F (Green's trace)
    if (quadrature) P.topRows<3>() += strain_gradient_stress(m, w, F4.topRows<3>(), i);
    w.deformation[i] = F4.topRows<3>();
    w.piola_b[i] = P * B;
    w.wave_modulus[i] = x.rest_wave_modulus[k];
    w.bad[i] = !(P.allFinite() && (x.det[k] > 0.0 || !inverted_is_fatal) && x.strain_squared[k] < kAbsurdStrain * kAbsurdStrain);
  };
  constexpr int kWidth = PaperSplitLanes::kWidth;
  pool.parallel_for(m.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i0 = begin; i0 < end; i0 += kWidth) {
      const int count = static_cast<int>(std::min<std::int64_t>(kWidth, end - i0));
      Mat43 F4[kWidth];
      bool in_lanes[kWidth] = {};
      PaperSplitLanes x;
      int lanes_used = 0;
      for (int k = 0; k < count; ++k) {
        const std::int64_t i = i0 + k;
        // 3x3 products in padded 4-row columns (one AVX register each): with 3-row columns the
        // compiler moves them through the stack in pieces that a wider load then waits on
        const bool held = w.is_held[i] != 0;
        F4[k] = held ? padded(w.held_deformation[i]) : Mat43(padded(Mat3::Identity()) + displacement_gradient(e, w.displacement, i) * e.correction[i]);
        in_lanes[k] = lanes_path && !held && law_of(i).model == MaterialModel::kOrganPaper;
        if (in_lanes[k]) x.set(k, law_of(i), F4[k].topRows<3>()), ++lanes_used;  // (the other lanes stay zero, unread)
      }
      if (lanes_used > 0) organ_paper_split_lanes(x);
      const double clamp = e.settings.inversion_clamp;
      for (int k = 0; k < count; ++k) {
        const std::int64_t i = i0 + k;
        // clamp_deformation's quick test: no stretch below the clamp, F used as it is
        const bool unclamped = !(clamp > 0.0) || (x.det[k] > 0.0 && 2.0 * x.det[k] >= clamp * x.F_squared[k]);
        if (in_lanes[k] && unclamped) finish_lane(i, F4[k], x, k);
        else finish_particle(i, F4[k], w.is_held[i] != 0);
      }
    }
  }, ThreadPool::kHeavyGrain);
  for (const GraspedParticle& g : s.grasped) w.is_held[static_cast<std::size_t>(g.particle)] = 0;

  // pass 2: forces, f_i = V_i sum_j (P_i B_i + P_j B_j) V_j grad W_ij  (eqs. 6-7, -dE/dx_i)
  //       = V_i (P_i B_i g_i + sum_j P_j B_j V_j grad W_ij),  g_i = sum_j V_j grad W_ij precomputed
  // The split integrator's operator comes out of the same loop: c_ij = H_i d_ij, e_ij = H_j d_ij,
  // q_i = H_i g_i, the mass part of the Jacobi diagonal and the volumetric force of the solve's
  // starting pressure (sigma0, which pass 1 took out of P, plus the last increment;
  // src/engine/volume_solve.cpp).
  // d'_ij, the force's coefficient: d_ij itself but with the quadratic correction (see model.h)
  const Vec3* force_coefficient = e.vgrad_force.empty() ? e.vgrad.data() : e.vgrad_force.data();
  if (quadrature) strain_gradient_forces(m, w, pool);
  if (!split) {
    pool.parallel_for(m.particle_count(), [&](std::int64_t begin, std::int64_t end) {
      for (std::int64_t i = begin; i < end; ++i) {
        const Vec4 f = w.piola_b[i] * e.vgrad_sum[i] + gather_products(e, force_coefficient, w.piola_b, i);
        w.force[i] += e.volume[i] * f.head<3>();
      }
    }, ThreadPool::kHeavyGrain);
    return;
  }
  VolumeSolveScratch& v = w.volume;
  // (the linear mode's d' is d itself: one set of loads for both)
  const bool one_coefficient = force_coefficient == e.vgrad.data();
  auto operator_pass = [&](auto one_tag, std::int64_t begin, std::int64_t end) {
    constexpr bool kOne = decltype(one_tag)::value;
    for (std::int64_t i = begin; i < end; ++i) {
      const Mat43& Hi = v.gradient[i];
      const std::int32_t shift = v.padded_begin[i] - e.neighbor_begin[i];  // pair a's place in the solve's lists
      Vec4 fx = Vec4::Zero(), fy = Vec4::Zero(), fz = Vec4::Zero(), diag = Vec4::Zero(), fp = Vec4::Zero();
      for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) {
        const std::int32_t j = e.neighbor[a];
        const Vec3 &d = e.vgrad[a], &df = kOne ? d : force_coefficient[a];
        const Mat43& PBj = w.piola_b[j];
        fx += PBj.col(0) * df.x(), fy += PBj.col(1) * df.y(), fz += PBj.col(2) * df.z();
        const Vec4 c = Hi * d;
        const Vec4 ej = v.gradient[j] * df;
        v.c[a + shift] = c.cast<float>();
        v.e[a + shift] = ej.cast<float>();
        fp += v.start_pressure[j] * ej;
        diag += c.cwiseAbs2().cwiseProduct(v.inverse_mass[j]);
      }
      const Vec4 q = Hi * e.vgrad_sum[i];
      v.q[i] = q;
      v.q_f[i] = q.cast<float>();
      v.start_force[i] = e.volume[i] * (v.start_pressure[i] * q + fp);  // f_vol of the solve's start
      const double qn = q.dot(v.normal[i]);
      v.diagonal_mass[i] = e.volume[i] * e.volume[i] *
                           std::max(0.0, diag.sum() + q.cwiseAbs2().dot(v.inverse_mass[i]) - v.inverse_mass[i][0] * qn * qn);
      const Vec4 f = w.piola_b[i] * e.vgrad_sum[i] + fx + fy + fz;
      w.force[i] += e.volume[i] * f.head<3>();
    }
  };
  pool.parallel_for(m.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    if (one_coefficient) operator_pass(std::true_type{}, begin, end);
    else operator_pass(std::false_type{}, begin, end);
  }, ThreadPool::kHeavyGrain);
  // A neighbour j that an instrument pushes is held along its normal n_j: the diagonal loses
  // M_j^-1 (c_ij . n_j)^2. Few particles are pushed, so this runs over them (in order: the same bits
  // for any thread count) rather than as a dot product in every pair of the loop above. Neighbours
  // are mutual (one support radius per body), so j's list names the i whose lists hold j.
  for (const std::int32_t j : v.pushed) {
    for (std::int32_t b = e.neighbor_begin[j]; b < e.neighbor_begin[j + 1]; ++b) {
      const std::int32_t i = e.neighbor[b];
      for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) {
        if (e.neighbor[a] != j) continue;
        const double cn = (v.gradient[i] * e.vgrad[a]).dot(v.normal[j]);
        v.diagonal_mass[i] = std::max(0.0, v.diagonal_mass[i] - e.volume[i] * e.volume[i] * v.inverse_mass[j][0] * cn * cn);
      }
    }
  }
}

double elastic_energy(const Model& m, const Scratch& w) {
  const ElasticModel& e = m.elastic;
  double energy = 0.0;
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    const MaterialLaw& law = e.laws[static_cast<std::size_t>(e.material_of_body[static_cast<std::size_t>(m.body_of[i])])];
    energy += e.volume[i] * strain_energy_density(law, w.deformation[i], e.settings.strain);
    if (!w.quadrature_energy.empty()) energy += w.quadrature_energy[i];
  }
  return energy;
}

}  // namespace lapsph
