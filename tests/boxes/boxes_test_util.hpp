#pragma once
// Point sets for the box fitting tests: rectangle outlines, L-shaped views, noise.
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace psa::test {

struct XY {
  std::vector<float> x, y;
  std::size_t size() const { return x.size(); }
  void push(double px, double py) {
    x.push_back(static_cast<float>(px));
    y.push_back(static_cast<float>(py));
  }
};

inline double deg(double d) { return d * std::numbers::pi / 180.0; }

// Points along the edges of an l x w rectangle centred at (cx, cy) with heading `yaw`: `per_edge` points on
// each of the four edges (all = true) or only on the two edges facing -x and -y of the box frame (an
// L-shaped view as a LiDAR sees a car).
inline XY rectangle_outline(double cx, double cy, double l, double w, double yaw, int per_edge, bool all = true) {
  XY out;
  const double c = std::cos(yaw), s = std::sin(yaw);
  auto put = [&](double u, double v) { out.push(cx + c * u - s * v, cy + s * u + c * v); };
  for (int i = 0; i <= per_edge; ++i) {
    const double t = static_cast<double>(i) / per_edge;
    put(-l / 2 + t * l, -w / 2);  // long edge
    put(-l / 2, -w / 2 + t * w);  // short edge
    if (all) {
      put(-l / 2 + t * l, w / 2);
      put(l / 2, -w / 2 + t * w);
    }
  }
  return out;
}

// `base` with Gaussian noise of `sigma` metres on both coordinates.
inline XY jittered(XY base, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, sigma);
  for (std::size_t i = 0; i < base.size(); ++i) {
    base.x[i] = static_cast<float>(base.x[i] + n(rng));
    base.y[i] = static_cast<float>(base.y[i] + n(rng));
  }
  return base;
}

// Uniform random points in a disc: no L-shape at all.
inline XY random_blob(double cx, double cy, double radius, int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  XY out;
  while (static_cast<int>(out.size()) < count) {
    const double a = u(rng), b = u(rng);
    if (a * a + b * b <= 1) out.push(cx + radius * a, cy + radius * b);
  }
  return out;
}

}  // namespace psa::test
