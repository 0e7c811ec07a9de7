#include "psa/common/box_overlap.hpp"

#include <algorithm>
#include <vector>

namespace psa {
namespace {

struct P2 {
  double x, y;
};

// Counter-clockwise footprint corners.
std::vector<P2> footprint(const Box3D& b) {
  std::vector<P2> out;
  for (const auto& c : b.bev_corners()) out.push_back({c[0], c[1]});
  return out;
}

double cross(const P2& o, const P2& a, const P2& b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

double polygon_area(const std::vector<P2>& p) {
  double s = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const P2& a = p[i];
    const P2& b = p[(i + 1) % p.size()];
    s += a.x * b.y - a.y * b.x;
  }
  return 0.5 * s;
}

// Sutherland-Hodgman: `subject` clipped by the convex counter-clockwise polygon `clip`.
std::vector<P2> clip_convex(std::vector<P2> subject, const std::vector<P2>& clip) {
  for (std::size_t e = 0; e < clip.size() && !subject.empty(); ++e) {
    const P2& a = clip[e];
    const P2& b = clip[(e + 1) % clip.size()];
    std::vector<P2> next;
    for (std::size_t i = 0; i < subject.size(); ++i) {
      const P2& p = subject[i];
      const P2& q = subject[(i + 1) % subject.size()];
      const double sp = cross(a, b, p), sq = cross(a, b, q);
      if (sp >= 0) next.push_back(p);
      if ((sp >= 0) != (sq >= 0)) {
        const double t = sp / (sp - sq);
        next.push_back({p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)});
      }
    }
    subject = std::move(next);
  }
  return subject;
}

}  // namespace

double bev_intersection_area(const Box3D& a, const Box3D& b) {
  if (a.l <= 0 || a.w <= 0 || b.l <= 0 || b.w <= 0) return 0;
  const auto inter = clip_convex(footprint(a), footprint(b));
  return inter.size() < 3 ? 0.0 : std::max(0.0, polygon_area(inter));
}

double bev_iou(const Box3D& a, const Box3D& b) {
  const double inter = bev_intersection_area(a, b);
  const double uni = std::max(0.0, a.l * a.w) + std::max(0.0, b.l * b.w) - inter;
  return uni > 0 ? std::clamp(inter / uni, 0.0, 1.0) : 0.0;
}

double vertical_overlap(const Box3D& a, const Box3D& b) {
  const double top = std::min(a.cz + 0.5 * a.h, b.cz + 0.5 * b.h), bottom = std::max(a.cz - 0.5 * a.h, b.cz - 0.5 * b.h);
  return std::max(0.0, top - bottom);
}

double box_iou_3d(const Box3D& a, const Box3D& b) {
  const double height = vertical_overlap(a, b);
  const double inter = height > 0 ? bev_intersection_area(a, b) * height : 0.0;
  const double uni = std::max(0.0, a.volume()) + std::max(0.0, b.volume()) - inter;
  return uni > 0 ? std::clamp(inter / uni, 0.0, 1.0) : 0.0;
}

}  // namespace psa
