// Stage: contact (paper Sec. 4). (model, controls, state) => (state.position, state.velocity,
// scratch.contact)
//
// Per substep, after the constraints:
//   1. instruments: every surface particle at the substep's start and end pose (velocity = the
//      difference over dt); grasped organ particles follow their instrument's frame
//   2. grid: counting sort of the organ particles (src/engine/contact_grid.cpp)
//   3. instrument-organ: each organ particle within the search radius of an instrument particle k
//      takes the nearest such k; the tool surface there is the facet through x_k with normal n_k
//      (a disc of one instrument spacing: beyond its rim, the rim), and an organ particle of
//      radius r = spacing/2 closer than r is pushed out onto it, by at most the surface's own
//      motion towards it plus contact.depenetration_speed dt in one substep (push_out). With the
//      pressure mask (eq. 11) the contact is shared by the instrument particles around j with
//      normalised kernel weights W(x_j - x_q) / sum W: the plane is their weighted plane, which
//      moves continuously as the instrument slides (the nearest particle's plane jumps facet to facet)
//   4. held tissue (opt-in: InstrumentModel::held_tissue_clearance): while jaws hold tissue, the
//      held particles are part of the instrument: a free particle of the same body closer to a
//      held one than the clearance (in lattice spacings) is pushed back out to it (push_out too)
//   5. organ-organ: surface particles of different bodies closer than r_i + r_j (or than they were
//      at rest, for organs that touch at rest) are pushed apart in inverse proportion to mass: all
//      the way (rigid), or through a pair compliance (contact.organ_stiffness) as XPBD does
// The velocity answer is an inelastic impulse with Coulomb friction (the paper's ref. [9]):
// J_n = -m v_rel.n (when approaching), |J_t| <= mu J_n. Organ-organ impulses are equal and opposite, so they conserve momentum. The
// corrections run serially in particle order (the organ-organ search for candidate pairs runs in
// parallel over fixed blocks of particles): the result is the same for any thread count.
#include <algorithm>
#include <cmath>
#include <limits>

#include "lapsph/engine/step.h"

namespace lapsph {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::int64_t kOrganBlock = 64;  // particles per block of the organ-organ search (fixed: the pairs' order)

// Inelastic impulse with Coulomb friction for relative velocity v_rel, normal n and effective mass m.
Vec3 impulse(const Vec3& v_rel, const Vec3& n, double m, double mu) {
  const double vn = v_rel.dot(n);
  if (vn >= 0.0) return Vec3::Zero();  // separating
  const double jn = -vn * m;
  const Vec3 vt = v_rel - vn * n;
  const double vt_norm = vt.norm();
  Vec3 j = jn * n;
  if (vt_norm > 0.0) j -= std::min(vt_norm * m, mu * jn) * (vt / vt_norm);
  return j;
}

// The stretch [lo, hi) of a part's particles (sorted by part-local z) that can reach the grid: its
// local z window is the grid box, grown by `reach`, projected on the part's z axis.
std::pair<std::int32_t, std::int32_t> part_window(const InstrumentModel& tool, const InstrumentPartModel& part, const Mat3& r,
                                                  const Vec3& origin, const SpatialGrid& grid, double reach) {
  const Vec3 axis = r.col(2);
  double z_lo = std::numeric_limits<double>::infinity(), z_hi = -z_lo;
  for (int c = 0; c < 8; ++c) {
    Vec3 corner = grid.lo;
    for (int a = 0; a < 3; ++a) corner[a] += (c >> a & 1) ? grid.dims[a] * grid.cell : 0.0;
    const double z = (corner - origin).dot(axis);
    z_lo = std::min(z_lo, z), z_hi = std::max(z_hi, z);
  }
  z_lo -= reach, z_hi += reach;
  const auto begin = tool.points.begin() + part.first, end = begin + part.count;
  const auto lo = std::lower_bound(begin, end, z_lo, [](const Vec3& p, double z) { return p.z() < z; });
  const auto hi = std::upper_bound(lo, end, z_hi, [](double z, const Vec3& p) { return z < p.z(); });
  return {static_cast<std::int32_t>(lo - tool.points.begin()), static_cast<std::int32_t>(hi - tool.points.begin())};
}

// World positions, velocities and normals of the instrument particles that can reach the grid.
void place_tools(const Model& m, const Controls& c, const State& s, double f0, double f1, double dt, double reach, ContactScratch& w) {
  w.tool_first.assign(1, 0);
  std::int32_t total = 0;
  for (const InstrumentModel& t : m.instruments) total += static_cast<std::int32_t>(t.points.size()), w.tool_first.push_back(total);
  w.tool_x.resize(static_cast<std::size_t>(total));
  w.tool_v.resize(static_cast<std::size_t>(total));
  w.tool_n.resize(static_cast<std::size_t>(total));
  w.tool_window.clear();
  for (std::size_t t = 0; t < m.instruments.size(); ++t) {
    const InstrumentModel& tool = m.instruments[t];
    const ToolPose p0 = tool_pose(tool, blend(s.tools[t].controls, c.tool_end[t], f0));
    const ToolPose p1 = tool_pose(tool, blend(s.tools[t].controls, c.tool_end[t], f1));
    for (std::size_t part = 0; part < tool.parts.size(); ++part) {
      const Mat3 r0 = p0.rotation * part_rotation(tool, static_cast<int>(part), p0.jaw);
      const Mat3 r1 = p1.rotation * part_rotation(tool, static_cast<int>(part), p1.jaw);
      const auto [lo, hi] = part_window(tool, tool.parts[part], r1, p1.origin, w.grid, reach);
      w.tool_window.emplace_back(w.tool_first[t] + lo, w.tool_first[t] + hi);
      for (std::int32_t k = lo; k < hi; ++k) {
        const std::int32_t g = w.tool_first[t] + k;
        w.tool_x[g] = p1.origin + r1 * tool.points[k];
        w.tool_n[g] = r1 * tool.normals[k];
        w.tool_v[g] = (w.tool_x[g] - (p0.origin + r0 * tool.points[k])) / dt;
      }
    }
  }
}

// How far a particle that an instrument surface (normal n, velocity v_tool) has found `depth` inside
// it is pushed out in one substep: all of what the surface's own motion towards it explains, and
// at most depenetration_speed dt more. A particle can be found deep inside at once, when the
// nearest facet changes (an edge, a jaw's tip, a thin part's far side); pushed out all the way, one
// moved 1.1 mm in a 23 us substep at 2.5 mm (48 m/s, 25x the liver's shear wave speed), and its
// neighbour, strained past what the step could take, was kicked to 9 m/s and inverted. The rest of
// the depth goes in the next substeps (README "Instruments, contact and haptics").
double push_out(const ContactModel& c, double depth, const Vec3& n, const Vec3& v_tool, double dt) {
  return std::min(depth, (std::max(0.0, v_tool.dot(n)) + c.depenetration_speed) * dt);
}

void tool_organ(const Model& m, State& s, ContactScratch& w, bool last_substep, double dt) {
  const bool record_contacts = m.integrator == IntegratorKind::kSplit;
  const SpatialGrid& grid = w.grid;
  const bool mask = m.contact.pressure_mask;
  double r_max = 0.0;
  for (double r : m.contact.radius) r_max = std::max(r_max, r);
  std::size_t window_base = 0;
  for (std::size_t t = 0; t < m.instruments.size(); window_base += m.instruments[t].parts.size(), ++t) {
    const InstrumentModel& tool = m.instruments[t];
    // the search radius: an organ particle touching the surface is within r + spacing of the
    // nearest instrument particle; the mask reaches one spacing further, over the particles around it
    const double search = r_max + (mask ? 2.0 : 1.0) * tool.spacing;
    const double search2 = search * search;
    const Kernel kernel{KernelKind::kWendlandC2, search};
    w.touched.clear();
    // part by part (the mask averages within one rigid part: a jaw's plane must not blend with
    // the other jaw's), then each organ particle keeps the part holding its nearest particle
    for (std::size_t part = 0; part < tool.parts.size(); ++part) {
      w.part_touched.clear();
      const auto [lo, hi] = w.tool_window[window_base + part];
      for (std::int32_t k = lo; k < hi; ++k) {
        const Vec3& p = w.tool_x[k];
        if (!grid.inside(p, search)) continue;
        grid.for_each_near(p, [&](std::int32_t j) {
          ++w.pairs_tested;
          const Vec3 rel = s.position[j] - p;
          const double d2 = rel.squaredNorm();
          if (d2 >= search2) return;
          ContactScratch::MaskSum& a = w.part_mask[j];
          if (a.best_d2 == kInf) w.part_touched.push_back(j);
          if (d2 < a.best_d2) a.best_d2 = d2, a.nearest = k;
          // the mask averages the facets that face particle j: not the far side of a thin jaw
          const double dq = rel.dot(w.tool_n[k]);
          if (mask && dq > -m.contact.radius[static_cast<std::size_t>(m.body_of[j])]) {
            const double wk = kernel.value(std::sqrt(d2));
            a.w += wk, a.d += wk * dq;
            a.p += wk * p, a.n += wk * w.tool_n[k], a.v += wk * w.tool_v[k];
          }
        });
      }
      for (std::int32_t j : w.part_touched) {
        ContactScratch::MaskSum& a = w.part_mask[j];
        if (w.mask[j].best_d2 == kInf) w.touched.push_back(j);
        if (a.best_d2 < w.mask[j].best_d2) w.mask[j] = a;
        a = {};
      }
    }
    std::sort(w.touched.begin(), w.touched.end());
    // while the jaws hold tissue they act through the grasp alone (and the held tissue, step 4):
    // their faces would pinch the tissue around the held particles against them
    const bool holding = std::any_of(s.grasped.begin(), s.grasped.end(), [&](const GraspedParticle& g) { return g.tool == static_cast<std::int32_t>(t); });
    std::int32_t touching = 0;
    for (std::int32_t j : w.touched) {
      const ContactScratch::MaskSum a = w.mask[j];
      const std::int32_t k = a.nearest;
      w.mask[j] = {};
      if (w.held[j] || m.inverse_mass[j] == 0.0) continue;
      const bool jaw = tool.parts[static_cast<std::size_t>(tool.part_of[k - w.tool_first[t]])].jaw != JawSide::kFixed;
      if (jaw && holding) continue;
      // the instrument's surface near particle j: the plane of its nearest particle, or with the
      // pressure mask (eq. 11) the kernel-weighted plane of the particles around it: normal
      // n = sum W n_q / |.|, distance the mean of (x - p_bar).n and sum W (x - x_q).n_q / sum W,
      // whose curvature errors cancel to second order
      Vec3 n = w.tool_n[k], v_tool = w.tool_v[k];
      double phi = (s.position[j] - w.tool_x[k]).dot(n);
      if (mask && a.w > 0.0 && a.n.norm() > 0.5 * a.w) {  // (normals that disagree: an edge; keep the nearest plane)
        n = a.n.normalized();
        v_tool = a.v / a.w;
        phi = 0.5 * ((s.position[j] - a.p / a.w).dot(n) + a.d / a.w);
      } else {
        // the nearest particle's facet is a disc of one instrument spacing around it, not a whole
        // plane: a particle beyond its rim (past an edge of the part, a jaw's tip or side) is as far
        // as the rim, and is pushed off the rim. The plane would push a particle beside a thin part
        // through it (up to 2 r in a substep), or carry one beside the part ahead of its face.
        const Vec3 rel = s.position[j] - w.tool_x[k];
        const Vec3 lateral = rel - phi * n;
        const double beyond = lateral.norm() - tool.spacing;
        if (beyond > 0.0) {
          const Vec3 off_rim = phi * n + (beyond / (beyond + tool.spacing)) * lateral;
          const double dist = off_rim.norm();
          if (dist > 0.0) n = off_rim / dist, phi = dist;
        }
      }
      const double r = m.contact.radius[static_cast<std::size_t>(m.body_of[j])];
      if (phi >= r) continue;
      ++touching;
      if (record_contacts) w.pushed.emplace_back(j, n);
      s.position[j] += push_out(m.contact, r - phi, n, v_tool, dt) * n;
      const Vec3 J = impulse(s.velocity[j] - v_tool, n, m.mass[j], tool.friction);
      s.velocity[j] += J * m.inverse_mass[j];
      w.tool_impulse[t] += J;
      w.tool_body_impulse[t * m.bodies.size() + static_cast<std::size_t>(m.body_of[j])] += J;
      if (last_substep) {
        w.contact_points.push_back(s.position[j]);
        w.tool_touches.emplace_back(static_cast<std::int32_t>(t), j);
        if (jaw) w.jaw_contacts.emplace_back(static_cast<std::int32_t>(t), j);
      }
    }
    w.tool_contacts[t] = std::max(w.tool_contacts[t], touching);
  }
}

// Held tissue is part of the jaws (step 4 above). Without it, while the jaws hold, nothing but
// elasticity keeps the free tissue beside the grasp out of the held tissue, and at fine spacings it
// flows in between held particles and inverts them. The impulse is a frictionless inelastic contact
// against the held particle, which moves with the jaws; the jaws apply it through the grasp, so it
// counts towards the holding force (grasp_impulse) as well as the instrument's contact force.
void held_tissue(const Model& m, State& s, ContactScratch& w, double dt) {
  const bool record_contacts = m.integrator == IntegratorKind::kSplit;
  for (const GraspedParticle& g : s.grasped) {
    const double spacings = m.instruments[static_cast<std::size_t>(g.tool)].held_tissue_clearance;
    if (spacings == 0.0) continue;
    const std::int32_t i = g.particle;
    const std::int32_t body = m.body_of[i];
    // the contact diameter 2r is the body's lattice spacing; the grid's cell is at least that
    const double clearance = spacings * 2.0 * m.contact.radius[static_cast<std::size_t>(body)];
    w.grid.for_each_near(s.position[i], [&](std::int32_t j) {
      if (w.held[j] || m.inverse_mass[j] == 0.0 || m.body_of[j] != body) return;
      const Vec3 d = s.position[j] - s.position[i];
      const double dist = d.norm();
      if (dist >= clearance || dist == 0.0) return;
      const Vec3 n = d / dist;
      s.position[j] += push_out(m.contact, clearance - dist, n, s.velocity[i], dt) * n;
      const Vec3 J = impulse(s.velocity[j] - s.velocity[i], n, m.mass[j], 0.0);
      s.velocity[j] += J * m.inverse_mass[j];
      w.tool_impulse[g.tool] += J;
      w.grasp_impulse[g.tool] += J;
      w.tool_body_impulse[static_cast<std::size_t>(g.tool) * m.bodies.size() + static_cast<std::size_t>(body)] += J;
      if (record_contacts) w.pushed.emplace_back(j, n);
    });
  }
}

void organ_organ(const Model& m, double dt, State& s, ContactScratch& w, ThreadPool& pool) {
  const SpatialGrid& grid = w.grid;
  const double inv_dt2 = 1.0 / (dt * dt);
  const double mu = m.contact.organ_friction;
  // each body's box around its surface particles: a particle farther than twice the largest contact
  // reach from every other body's box (a margin for the corrections made during this pass) can
  // touch none of them, and skips the 27-cell search; in the default scene that is most of them
  const std::size_t bodies = m.bodies.size();
  w.body_lo.assign(bodies, Vec3::Constant(std::numeric_limits<double>::infinity()));
  w.body_hi.assign(bodies, Vec3::Constant(-std::numeric_limits<double>::infinity()));
  double reach_max = 0.0;
  for (double r : m.contact.radius) reach_max = std::max(reach_max, 2.0 * r);
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    if (!m.contact.surface[i]) continue;
    const auto b = static_cast<std::size_t>(m.body_of[i]);
    w.body_lo[b] = w.body_lo[b].cwiseMin(s.position[i]), w.body_hi[b] = w.body_hi[b].cwiseMax(s.position[i]);
  }
  const double margin = 2.0 * reach_max;
  auto near_another_body = [&](std::int32_t i) {
    const Vec3& x = s.position[i];
    for (std::size_t b = 0; b < bodies; ++b) {
      if (static_cast<std::int32_t>(b) == m.body_of[i]) continue;
      if (((x - w.body_hi[b]).cwiseMax(w.body_lo[b] - x).array() < margin).all()) return true;  // inside the grown box
    }
    return false;
  };
  // the search, in parallel over fixed blocks of particles: the pairs that can come within their
  // reach during the pass (the corrections move particles less than the margin), each block's in
  // the order the serial pass below takes them, whatever the thread count
  const std::int64_t count = m.particle_count(), blocks = (count + kOrganBlock - 1) / kOrganBlock;
  w.organ_candidates.resize(static_cast<std::size_t>(blocks));
  pool.parallel_for(blocks, [&](std::int64_t b0, std::int64_t b1) {
    for (std::int64_t b = b0; b < b1; ++b) {
      auto& pairs = w.organ_candidates[static_cast<std::size_t>(b)];
      pairs.clear();
      for (auto i = static_cast<std::int32_t>(b * kOrganBlock); i < std::min(count, (b + 1) * kOrganBlock); ++i) {
        if (!m.contact.surface[i] || !near_another_body(i)) continue;
        const std::int32_t bi = m.body_of[i];
        const double ri = m.contact.radius[static_cast<std::size_t>(bi)];
        grid.for_each_near(s.position[i], [&](std::int32_t j) {
          if (j <= i || m.body_of[j] == bi || !m.contact.surface[j]) return;
          const double reach = ri + m.contact.radius[static_cast<std::size_t>(m.body_of[j])] + margin;
          if ((s.position[i] - s.position[j]).squaredNorm() < reach * reach) pairs.emplace_back(i, j);
        });
      }
    }
  }, 1);
  // the corrections, Gauss-Seidel in particle order
  for (const auto& pairs : w.organ_candidates) {
    for (const auto& [i, j] : pairs) {
      const std::int32_t bi = m.body_of[i];
      const double ri = m.contact.radius[static_cast<std::size_t>(bi)];
      const double wi = w.held[i] ? 0.0 : m.inverse_mass[i], wj = w.held[j] ? 0.0 : m.inverse_mass[j];
      if (wi + wj == 0.0) continue;
      const double reach = ri + m.contact.radius[static_cast<std::size_t>(m.body_of[j])];
      const Vec3 d = s.position[i] - s.position[j];
      const double dist2 = d.squaredNorm();
      if (dist2 >= reach * reach) continue;
      // organs that overlap at rest keep their rest distance: only closer than that is contact
      const double limit = std::min(reach, (m.rest_position[i] - m.rest_position[j]).norm());
      const double dist = std::sqrt(dist2);
      if (dist >= limit || dist == 0.0) continue;
      ++w.organ_pairs;
      // compliant (XPBD, one pass a substep): a pair of compliance a moves by C / (w_i + w_j + a / dt^2),
      // the implicit step of a spring of stiffness 1/a, so it is stable and the same at any dt;
      // rigid (a = 0) it is projected back to its distance
      const Vec3 n = d / dist;
      const double compliance = m.contact.organ_compliance.empty() ? 0.0
                                    : m.contact.organ_compliance[static_cast<std::size_t>(bi)] +
                                          m.contact.organ_compliance[static_cast<std::size_t>(m.body_of[j])];
      const Vec3 corr = (limit - dist) / (wi + wj + compliance * inv_dt2) * n;
      s.position[i] += wi * corr;
      s.position[j] -= wj * corr;
      // the move is a velocity over the substep as well (XPBD's v = (x - x_prev) / dt): a move alone
      // leaves the pair approaching, the next drift takes it back in, and the surface rings
      s.velocity[i] += (wi / dt) * corr;
      s.velocity[j] -= (wj / dt) * corr;
      const Vec3 J = impulse(s.velocity[i] - s.velocity[j], n, 1.0 / (wi + wj), mu);
      s.velocity[i] += wi * J;
      s.velocity[j] -= wj * J;
    }
  }
}

}  // namespace

void begin_contact_tick(const Model& m, Scratch& scratch) {
  ContactScratch& w = scratch.contact;
  const std::size_t n = m.rest_position.size();
  if (w.mask.size() != n) w.held.assign(n, 0), w.mask.assign(n, {}), w.part_mask.assign(n, {});
  w.tool_impulse.assign(m.instruments.size(), Vec3::Zero());
  w.grasp_impulse.assign(m.instruments.size(), Vec3::Zero());
  w.grasp_rotation.resize(m.instruments.size(), Mat3::Identity());  // set by step_tick and follow_grasps
  w.tool_body_impulse.assign(m.instruments.size() * m.bodies.size(), Vec3::Zero());
  w.tool_contacts.assign(m.instruments.size(), 0);
  w.pairs_tested = w.organ_pairs = 0;
}

void resolve_contacts(const Model& m, const Controls& c, double f0, double f1, double dt, State& s, Scratch& scratch, ThreadPool& pool) {
  ContactScratch& w = scratch.contact;
  const bool last = f1 >= 1.0;
  if (last) w.contact_points.clear(), w.jaw_contacts.clear(), w.tool_touches.clear();
  for (const GraspedParticle& g : s.grasped) w.held[g.particle] = 1;
  if (!m.instruments.empty()) follow_grasps(m, c, s, f0, f1, dt, w);
  build_grid(m, s, w.grid);
  if (!m.instruments.empty()) {
    double reach = 0.0;  // the farthest an organ particle can interact with an instrument particle
    for (double r : m.contact.radius) reach = std::max(reach, r);
    for (const InstrumentModel& t : m.instruments) reach = std::max(reach, reach + 2.0 * t.spacing);
    place_tools(m, c, s, f0, f1, dt, reach, w);
    w.pushed.clear();
    tool_organ(m, s, w, last, dt);
    if (!s.grasped.empty()) held_tissue(m, s, w, dt);
    if (m.integrator == IntegratorKind::kSplit) {  // by particle; the first instrument's normal where two push
      std::stable_sort(w.pushed.begin(), w.pushed.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      s.tool_contact.clear(), s.tool_contact_normal.clear();
      for (const auto& [j, n] : w.pushed)
        if (s.tool_contact.empty() || s.tool_contact.back() != j) s.tool_contact.push_back(j), s.tool_contact_normal.push_back(n);
    }
  }
  if (m.contact.organ_organ) organ_organ(m, dt, s, w, pool);
  for (const GraspedParticle& g : s.grasped) w.held[g.particle] = 0;
}

double tool_travel(const Model& m, const Controls& c, const State& s) {
  double travel = 0.0;
  for (std::size_t t = 0; t < m.instruments.size(); ++t) {
    const InstrumentModel& tool = m.instruments[t];
    const ToolPose p0 = tool_pose(tool, s.tools[t].controls), p1 = tool_pose(tool, c.tool_end[t]);
    for (std::size_t part = 0; part < tool.parts.size(); ++part) {
      const Mat3 r0 = p0.rotation * part_rotation(tool, static_cast<int>(part), p0.jaw);
      const Mat3 r1 = p1.rotation * part_rotation(tool, static_cast<int>(part), p1.jaw);
      const InstrumentPartModel& pm = tool.parts[part];
      for (std::int32_t k = pm.first; k < pm.first + pm.count; ++k)
        travel = std::max(travel, (p1.origin + r1 * tool.points[k] - p0.origin - r0 * tool.points[k]).squaredNorm());
    }
  }
  return std::sqrt(travel);
}

}  // namespace lapsph
