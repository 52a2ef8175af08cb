// Rest-state precompute for total-Lagrangian SPH (paper Sec. 3.1): neighbours within the kernel
// support, kernel values and gradients, rest densities, and the Bonet-Lok gradient correction.
//
// Correction: M_i = sum_j V_j (X_j - X_i) grad W_ij^T is symmetric positive semi-definite for a
// radial kernel and ~I in a full neighbourhood. B_i = M_i^+ in F_i = I + sum_j V_j (u_j - u_i)
// grad W_ij^T B_i reproduces any affine field exactly (README.md, "Physics notes"). Thin parts make M_i
// rank-deficient: eigenvalues below kRankTolerance * the largest are dropped by the pseudo-inverse,
// so the directions a neighbourhood cannot see keep F = I instead of inventing a strain.
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "lapsph/build/build_model.h"
#include "lapsph/engine/spatial_grid.h"

namespace lapsph {
namespace {

constexpr double kRankTolerance = 1e-2;
constexpr double kQuadraticRankTolerance = 1e-6;  // of S's largest eigenvalue (below: a quadratic the neighbours cannot tell from a linear field)

// Neighbours of every particle of one body within h, by the uniform grid of its rest positions
// (cells of edge h, so the 27 cells around a particle hold all of them).
void find_neighbors(const Model& m, const BodyModel& body, double h, std::vector<std::vector<std::int32_t>>& out) {
  SpatialGrid grid;
  const std::span<const Vec3> rest(m.rest_position.data() + body.first, static_cast<std::size_t>(body.count));
  grid.build(rest, h);
  const double h2 = h * h;
  for (std::int32_t i = body.first; i < body.first + body.count; ++i) {
    std::vector<std::int32_t>& list = out[static_cast<std::size_t>(i)];
    grid.for_each_near(m.rest_position[i], [&](std::int32_t local) {
      const std::int32_t j = body.first + local;
      if (j != i && (m.rest_position[j] - m.rest_position[i]).squaredNorm() < h2) list.push_back(j);
    });
    std::sort(list.begin(), list.end());  // a fixed order: sums over neighbours are reproducible
  }
}

// The quadratic (second-order) correction, for particles whose neighbourhood spans all three axes.
// Bonet-Lok's corrected gradient is the linear least-squares fit of u_j - u_i over the neighbours
// with weights w_j = V_j (-W'(r)/r): a_j = M^-1 w_j X_ji, with M = sum_j w_j X_ji X_ji^T. Where the
// neighbourhood is one-sided (a free surface, a clamp face), the quadratic part of u leaks into that
// fit: in bending, the outer fibre's strain is read at the neighbourhood's centre, inside the body,
// and the beam is too soft. Fitting the six quadratic monomials Q_j of X_ji as well, and keeping the
// linear part, gives the gradient exactly for every quadratic field (README Physics notes 9):
//   Gamma = M^-1 sum_j w_j X_ji Q_j^T,  Qp_j = Q_j - Gamma^T X_ji,  S = sum_j w_j Qp_j Qp_j^T
//   a_j = M^-1 w_j X_ji - Gamma S^+ w_j Qp_j
// A full, symmetric neighbourhood has Gamma = 0: the interior keeps Bonet-Lok's gradient. Where the
// neighbours lie on two layers only, a quadratic such as z^2 equals a linear field there: S^+ drops
// that direction, and linear fields stay exact whatever S's rank.
// F_i = I + sum_j (u_j - u_i) a_j^T is stored as vgrad[a] = M a_j (so F = I + G B as before), and
// the force -dE/dx of the energy sum_i V_i W(F_i) then needs each pair's reverse coefficient:
// f_i = V_i (P_i B_i g_i + sum_k P_k B_k d'_ik) with d'_ik = -(V_k / V_i) vgrad(k -> i).
void quadratic_correction(const Model& m, ElasticModel& e) {
  const std::int32_t n = m.particle_count();
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  using Mat36 = Eigen::Matrix<double, 3, 6>;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  auto monomials = [](const Vec3& X) {
    Vec6 q;
    q << X.x() * X.x(), X.x() * X.y(), X.x() * X.z(), X.y() * X.y(), X.y() * X.z(), X.z() * X.z();
    return q;
  };
  std::vector<Vec3> coefficient = e.vgrad;  // F's per-pair coefficient (Bonet-Lok where unchanged)
  const bool quadrature = e.settings.second_order_quadrature;
  if (quadrature) {
    e.hessian.assign(e.neighbor.size(), Mat3::Zero());
    e.hessian_sum.assign(static_cast<std::size_t>(n), Mat3::Zero());
    e.quadrature_weight.resize(static_cast<std::size_t>(n));
    for (std::int32_t i = 0; i < n; ++i) e.quadrature_weight[i] = std::pow(e.volume[i], 2.0 / 3.0) / 24.0;
    for (const BodyModel& body : m.bodies) {
      const MaterialLaw& law = e.laws[static_cast<std::size_t>(body.material)];
      const double G = law.rest_shear_modulus(), K = law.rest_bulk_modulus();
      // the split integrator keeps its explicit part free of the bulk stiffness: shear only there
      e.quadrature_lambda.push_back(m.integrator == IntegratorKind::kSplit ? 0.0 : K - 2.0 / 3.0 * G);
      e.quadrature_mu.push_back(G);
    }
  }
  for (std::int32_t i = 0; i < n; ++i) {
    if (e.rank[i] < 3) continue;
    const std::int32_t begin = e.neighbor_begin[i], end = e.neighbor_begin[i + 1];
    Mat3 M = Mat3::Zero();
    Mat36 LQ = Mat36::Zero();
    for (std::int32_t a = begin; a < end; ++a) {
      const Vec3 X = m.rest_position[e.neighbor[a]] - m.rest_position[i];
      const double w = e.vgrad[a].dot(X) / X.squaredNorm();  // V_j (-W'/r): d_ij = w X_ji
      M += w * X * X.transpose();
      LQ += w * X * monomials(X).transpose();
    }
    const Mat3 Minv = M.inverse();
    const Mat36 Gamma = Minv * LQ;
    Mat6 S = Mat6::Zero();
    for (std::int32_t a = begin; a < end; ++a) {
      const Vec3 X = m.rest_position[e.neighbor[a]] - m.rest_position[i];
      const double w = e.vgrad[a].dot(X) / X.squaredNorm();
      const Vec6 qp = monomials(X) - Gamma.transpose() * X;
      S += w * qp * qp.transpose();
    }
    // S is symmetric positive semi-definite: its SVD is its eigendecomposition
    const Eigen::JacobiSVD<Mat6> svd(S, Eigen::ComputeFullU);
    const Vec6 sigma = svd.singularValues();  // descending
    Mat6 Sinv = Mat6::Zero();
    for (int c = 0; c < 6; ++c)
      if (sigma[0] > 0.0 && sigma[c] > kQuadraticRankTolerance * sigma[0]) Sinv += svd.matrixU().col(c) * svd.matrixU().col(c).transpose() / sigma[c];
    const Mat36 K = Gamma * Sinv;
    Vec3 sum = Vec3::Zero();
    Mat3 hessian_sum = Mat3::Zero();
    for (std::int32_t a = begin; a < end; ++a) {
      const Vec3 X = m.rest_position[e.neighbor[a]] - m.rest_position[i];
      const double w = e.vgrad[a].dot(X) / X.squaredNorm();
      const Vec6 qp = monomials(X) - Gamma.transpose() * X;
      const Vec3 coeff = w * (Minv * X - K * qp);  // a_j
      coefficient[a] = M * coeff;  // B_i = M^-1 is applied in the force pass
      sum += coefficient[a];
      if (quadrature) {  // the fit's quadratic coefficients c = sum_j w_j S^+ Qp_j (u_j - u_i), as a Hessian
        const Vec6 h = w * (Sinv * qp);
        Mat3 H;
        H << 2 * h[0], h[1], h[2], h[1], 2 * h[3], h[4], h[2], h[4], 2 * h[5];
        e.hessian[a] = H;
        hessian_sum += H;
      }
    }
    e.vgrad_sum[i] = sum;
    if (quadrature) e.hessian_sum[i] = hessian_sum;
  }
  // the force's reverse coefficients: pair (i, k) in i's list reads k's coefficient for i
  e.vgrad_force.resize(e.neighbor.size());
  if (quadrature) e.hessian_reverse.assign(e.neighbor.size(), Mat3::Zero());
  for (std::int32_t i = 0; i < n; ++i) {
    for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) {
      const std::int32_t k = e.neighbor[a];
      const auto first = e.neighbor.begin() + e.neighbor_begin[k], last = e.neighbor.begin() + e.neighbor_begin[k + 1];
      const auto back = std::lower_bound(first, last, i);  // neighbours are mutual and sorted
      e.vgrad_force[a] = -(e.volume[k] / e.volume[i]) * coefficient[static_cast<std::size_t>(back - e.neighbor.begin())];
      if (quadrature) e.hessian_reverse[a] = e.hessian[static_cast<std::size_t>(back - e.neighbor.begin())];
    }
  }
  e.vgrad = std::move(coefficient);
}

}  // namespace

void precompute_elastic(Model& m, const ElasticityDesc& settings, const std::vector<MaterialDesc>& materials) {
  ElasticModel& e = m.elastic;
  e.settings = settings;
  e.enabled = settings.enabled;
  for (const MaterialDesc& d : materials) e.laws.push_back(material_law(d, settings.stiffening_cap));
  if (!e.enabled) return;

  const std::int32_t n = m.particle_count();
  std::vector<std::vector<std::int32_t>> lists(static_cast<std::size_t>(n));
  for (const BodyModel& body : m.bodies) {
    Kernel k{e.settings.kernel, e.settings.support * body.spacing};
    e.kernel.push_back(k);
    const MaterialLaw& law = e.laws[static_cast<std::size_t>(body.material)];
    const double G = law.rest_shear_modulus(), K = law.rest_bulk_modulus();
    e.youngs_modulus.push_back(9.0 * K * G / (3.0 * K + G));
    find_neighbors(m, body, k.h, lists);
  }

  e.neighbor_begin.assign(static_cast<std::size_t>(n) + 1, 0);
  for (std::int32_t i = 0; i < n; ++i) e.neighbor_begin[i + 1] = e.neighbor_begin[i] + static_cast<std::int32_t>(lists[i].size());
  e.neighbor.resize(static_cast<std::size_t>(e.neighbor_begin[n]));
  e.vgrad.resize(e.neighbor.size());
  e.vw.resize(e.neighbor.size());
  e.correction.assign(static_cast<std::size_t>(n), Mat3::Identity());
  e.rank.assign(static_cast<std::size_t>(n), 3);
  e.density.assign(static_cast<std::size_t>(n), 0.0);
  e.vgrad_sum.assign(static_cast<std::size_t>(n), Vec3::Zero());
  for (const BodyModel& body : m.bodies) e.material_of_body.push_back(body.material);

  // rest densities by kernel summation (paper Sec. 3.1), and the volumes the SPH sums use
  for (std::int32_t i = 0; i < n; ++i) {
    const Kernel& k = e.kernel[static_cast<std::size_t>(m.body_of[i])];
    double rho = m.mass[i] * k.value(0.0);
    for (const std::int32_t j : lists[i]) rho += m.mass[j] * k.value((m.rest_position[i] - m.rest_position[j]).norm());
    e.density[i] = rho;
  }
  e.volume = m.volume;
  if (e.settings.kernel_sum_volumes)
    for (std::int32_t i = 0; i < n; ++i) e.volume[i] = m.mass[i] / e.density[i];

  for (std::int32_t i = 0; i < n; ++i) {
    const Kernel& k = e.kernel[static_cast<std::size_t>(m.body_of[i])];
    Mat3 M = Mat3::Zero();
    for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) {
      const std::int32_t j = lists[i][static_cast<std::size_t>(a - e.neighbor_begin[i])];
      const Vec3 d = m.rest_position[i] - m.rest_position[j];
      const double r = d.norm();
      e.neighbor[a] = j;
      e.vgrad[a] = e.volume[j] * k.derivative(r) / r * d;  // V_j grad_i W(X_i - X_j)
      e.vw[a] = e.volume[j] * k.value(r);
      M += (-d) * e.vgrad[a].transpose();
      e.vgrad_sum[i] += e.vgrad[a];
    }
    Eigen::SelfAdjointEigenSolver<Mat3> eig(0.5 * (M + M.transpose()));
    const Vec3 lambda = eig.eigenvalues();
    const double largest = lambda.cwiseAbs().maxCoeff();
    Mat3 pinv = Mat3::Zero();
    int rank = 0;
    for (int c = 0; c < 3; ++c) {
      if (largest > 0.0 && lambda[c] > kRankTolerance * largest) {
        const Vec3 v = eig.eigenvectors().col(c);
        pinv += v * v.transpose() / lambda[c];
        ++rank;
      }
    }
    e.rank[i] = static_cast<std::int8_t>(rank);
    if (e.settings.correction) e.correction[i] = pinv;
  }
  if (e.settings.correction && e.settings.correction_order == 2) quadratic_correction(m, e);
}

}  // namespace lapsph
