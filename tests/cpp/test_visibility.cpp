// The z-buffer and vertex visibility (cpp/render): two spheres one behind the other against their
// analytic truth, the fill rule (every pixel centre drawn exactly once), exact perspective depth of
// planes at every downscale, the near plane, determinism and refused input.
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>
#include <vector>

#include "render/depth_buffer.h"
#include "render/vertex_normals.h"
#include "render/visibility.h"
#include "test_harness.h"

namespace {

using tc::RowMatrixX3d;
using tc::RowMatrixX3i;

struct Mesh {
  RowMatrixX3d vertices;
  RowMatrixX3i faces;
};

/// A 640 x 480 camera at the origin looking down +z (x right, y down).
tc::PinholeView test_view() {
  tc::PinholeView view;
  view.camera.fx = 800;
  view.camera.fy = 800;
  view.camera.cx = 319.5;
  view.camera.cy = 239.5;
  view.width = 640;
  view.height = 480;
  return view;
}

/// An icosahedron subdivided `levels` times onto the sphere (centre, radius), wound outwards.
Mesh icosphere(int levels, const Eigen::Vector3d& centre, double radius) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<int, int>, int> middle;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = middle.find(key);
      if (it != middle.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return middle[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const auto& tri : f) {
      const int a = mid(tri[0], tri[1]), b = mid(tri[1], tri[2]), c = mid(tri[2], tri[0]);
      next.insert(next.end(), {{tri[0], a, c}, {tri[1], b, a}, {tri[2], c, b}, {a, b, c}});
    }
    f = next;
  }
  Mesh m;
  m.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
  m.faces.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (std::size_t i = 0; i < v.size(); ++i) m.vertices.row(i) = (centre + radius * v[i]).transpose();
  for (std::size_t i = 0; i < f.size(); ++i) m.faces.row(i) = f[i].transpose();
  return m;
}

Mesh join(const Mesh& a, const Mesh& b) {
  Mesh m;
  m.vertices.resize(a.vertices.rows() + b.vertices.rows(), 3);
  m.vertices << a.vertices, b.vertices;
  m.faces.resize(a.faces.rows() + b.faces.rows(), 3);
  m.faces << a.faces, (b.faces.array() + static_cast<int>(a.vertices.rows())).matrix();
  return m;
}

/// A grid of (n + 1)^2 vertices over the quad corner + s e0 + t e1, s, t in [0, 1], two triangles a cell.
Mesh grid_quad(const Eigen::Vector3d& corner, const Eigen::Vector3d& e0, const Eigen::Vector3d& e1, int n) {
  Mesh m;
  m.vertices.resize((n + 1) * (n + 1), 3);
  m.faces.resize(2 * n * n, 3);
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; j <= n; ++j) m.vertices.row(i * (n + 1) + j) = (corner + e0 * i / n + e1 * j / n).transpose();
  }
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const int a = i * (n + 1) + j, b = a + 1, c = a + n + 1, d = c + 1;
      m.faces.row(2 * (i * n + j)) << a, c, b;
      m.faces.row(2 * (i * n + j) + 1) << b, c, d;
    }
  }
  return m;
}

/// Full-resolution pixel of the centre of grid pixel (i, j) at `downscale`.
Eigen::Vector2d grid_centre(int i, int j, int downscale) {
  return Eigen::Vector2d(downscale * i + 0.5 * (downscale - 1), downscale * j + 0.5 * (downscale - 1));
}

/// Depth along the ray of full-resolution pixel u of `view` (identity rotation, no translation,
/// no skew) to the plane n . x = d.
double ray_plane_depth(const tc::PinholeView& view, const Eigen::Vector2d& u, const Eigen::Vector3d& n, double d) {
  const Eigen::Vector3d ray((u[0] - view.camera.cx) / view.camera.fx, (u[1] - view.camera.cy) / view.camera.fy, 1.0);
  return d / n.dot(ray);
}

int covered(const tc::DepthBuffer& buffer) {
  int count = 0;
  for (int y = 0; y < buffer.height(); ++y) {
    for (int x = 0; x < buffer.width(); ++x) count += buffer.triangle(x, y) >= 0;
  }
  return count;
}

}  // namespace

TC_TEST(spheres_front_seen_hidden_and_back_faces_and_rims_not) {
  const Eigen::Vector3d front_c(0, 0, 3), back_c(0.35, 0, 5);
  const double front_r = 0.3, back_r = 0.5;
  const Mesh front = icosphere(4, front_c, front_r), back = icosphere(4, back_c, back_r);
  const Mesh scene = join(front, back);
  const tc::PinholeView view = test_view();
  const double f = view.camera.fx;
  // Pixels (about: f times the angle) from the ray of v inwards to the outline of sphere (c, r):
  // negative outside its disc.
  auto inside_outline = [f](const Eigen::Vector3d& v, const Eigen::Vector3d& c, double r) {
    return f * (std::asin(r / c.norm()) - std::acos(std::clamp(v.normalized().dot(c.normalized()), -1.0, 1.0)));
  };
  for (int s : {1, 2, 4}) {
    tc::VisibilityOptions o;
    o.downscale = s;
    const tc::VisibleVertices seen = tc::visible_vertices(scene.vertices, scene.faces, RowMatrixX3d(0, 3), view, o);
    TC_REQUIRE(seen.sight.size() == static_cast<std::size_t>(scene.vertices.rows()));
    const double reach = o.rim_px + 1.25 * s + 3;  // the rim test's window, and three pixels (steep sides)
    int clearly_visible = 0, missed = 0, hidden = 0, hidden_seen = 0, back = 0, back_seen = 0, rim = 0, rim_seen = 0;
    for (Eigen::Index i = 0; i < scene.vertices.rows(); ++i) {
      const Eigen::Vector3d v = scene.vertices.row(i).transpose();
      const bool on_front = i < front.vertices.rows();
      const Eigen::Vector3d c = on_front ? front_c : back_c;
      const double facing = (v - c).normalized().dot(-v.normalized());
      const double own_rim = inside_outline(v, c, on_front ? front_r : back_r);
      const double behind_front = on_front ? -1e9 : inside_outline(v, front_c, front_r);
      const bool is_seen = seen.sight[i] == tc::VertexSight::kSeen;
      if (facing > o.min_facing_cos + 0.1 && own_rim > reach && behind_front < -reach) {
        ++clearly_visible;
        missed += !is_seen;
      }
      if (behind_front > 2) {
        ++hidden;
        hidden_seen += is_seen;
      }
      if (facing < 0) {
        ++back;
        back_seen += is_seen;
      }
      if (facing > 0 && (own_rim < o.rim_px || std::abs(behind_front) < o.rim_px)) {
        ++rim;
        rim_seen += is_seen;
      }
    }
    TC_CHECK(clearly_visible > 700);
    TC_CHECK(hidden > 300);
    TC_CHECK(back > 2500);
    TC_CHECK(rim > 50);
    TC_CHECK(missed == 0);
    TC_CHECK(hidden_seen == 0);
    TC_CHECK(back_seen == 0);
    TC_CHECK(rim_seen == 0);
    // The outputs line up: ascending ids, their pixels and depths.
    TC_REQUIRE(seen.pixels.size() == seen.ids.size() && seen.depths.size() == seen.ids.size());
    TC_CHECK(std::is_sorted(seen.ids.begin(), seen.ids.end()));
    for (std::size_t k = 0; k < seen.ids.size(); ++k) {
      const Eigen::Vector3d v = scene.vertices.row(seen.ids[k]).transpose();
      TC_CHECK_NEAR(seen.depths[k], v[2], 1e-12);
      TC_CHECK_NEAR(seen.pixels[k][0], f * v[0] / v[2] + view.camera.cx, 1e-9);
      TC_CHECK_NEAR(seen.pixels[k][1], f * v[1] / v[2] + view.camera.cy, 1e-9);
    }
  }
}

TC_TEST(sphere_is_watertight_its_silhouette_fully_covered) {
  const Eigen::Vector3d c(0.05, -0.03, 2.0);
  const double r = 0.4;
  const Mesh sphere = icosphere(3, c, r);
  const tc::PinholeView view = test_view();
  // The polyhedron contains the sphere of radius r cos(half the largest edge's angle): a pixel
  // centre whose ray passes that sphere lies inside the silhouette.
  double inner = r;
  for (Eigen::Index k = 0; k < sphere.faces.rows(); ++k) {
    const Eigen::Vector3d a = sphere.vertices.row(sphere.faces(k, 0)), b = sphere.vertices.row(sphere.faces(k, 1)),
                          d = sphere.vertices.row(sphere.faces(k, 2));
    const Eigen::Vector3d n = (b - a).cross(d - a).normalized();
    inner = std::min(inner, std::abs(n.dot(a - c)));
  }
  for (int s : {1, 2, 4}) {
    tc::DepthBuffer buffer(view, s, 0.05);
    buffer.render(sphere.vertices, sphere.faces);
    int inside = 0, holes = 0, outside_drawn = 0;
    for (int y = 0; y < buffer.height(); ++y) {
      for (int x = 0; x < buffer.width(); ++x) {
        const Eigen::Vector2d u = grid_centre(x, y, s);
        const Eigen::Vector3d ray =
            Eigen::Vector3d((u[0] - view.camera.cx) / view.camera.fx, (u[1] - view.camera.cy) / view.camera.fy, 1).normalized();
        const double miss = c.cross(ray).norm();  // distance of the ray from the centre
        if (miss < inner) {
          ++inside;
          holes += buffer.triangle(x, y) < 0;
        }
        if (miss > r) outside_drawn += buffer.triangle(x, y) >= 0;
      }
    }
    TC_CHECK(inside > 1000 / (s * s));
    TC_CHECK(holes == 0);
    TC_CHECK(outside_drawn == 0);
    // Culling the back faces of the closed sphere changes nothing but, at most, a pixel centre
    // lying exactly on the outline.
    tc::DepthBuffer culled(view, s, 0.05, true);
    culled.render(sphere.vertices, sphere.faces);
    int differ = 0, drawn_back = 0;
    for (int y = 0; y < buffer.height(); ++y) {
      for (int x = 0; x < buffer.width(); ++x) {
        const bool both = buffer.triangle(x, y) >= 0 && culled.triangle(x, y) >= 0;
        differ += both ? buffer.inverse_depth(x, y) != culled.inverse_depth(x, y) : buffer.triangle(x, y) != culled.triangle(x, y);
        if (culled.triangle(x, y) >= 0) {  // a front face: its normal points towards the camera
          const Eigen::Vector3d a = sphere.vertices.row(sphere.faces(culled.triangle(x, y), 0));
          const Eigen::Vector3d b = sphere.vertices.row(sphere.faces(culled.triangle(x, y), 1));
          const Eigen::Vector3d d = sphere.vertices.row(sphere.faces(culled.triangle(x, y), 2));
          drawn_back += (b - a).cross(d - a).dot(-a) <= 0;
        }
      }
    }
    TC_CHECK_LE(differ, 2);
    TC_CHECK(drawn_back == 0);
  }
  // A lone triangle turned away from the camera is drawn, or culled.
  RowMatrixX3d tri(3, 3);
  tri << 0, 0, 2, 0.1, 0, 2, 0, 0.1, 2;  // normal (b - a) x (c - a) along +z: away from the camera
  const RowMatrixX3i one = (RowMatrixX3i(1, 3) << 0, 1, 2).finished();
  tc::DepthBuffer both_sides(view, 1, 0.05, false), front_only(view, 1, 0.05, true);
  both_sides.render(tri, one);
  front_only.render(tri, one);
  TC_CHECK(covered(both_sides) > 100);
  TC_CHECK(covered(front_only) == 0);
  front_only.render(tri, (RowMatrixX3i(1, 3) << 0, 2, 1).finished());
  TC_CHECK(covered(front_only) == covered(both_sides));
}

TC_TEST(fill_rule_draws_each_pixel_centre_exactly_once) {
  // A fronto-parallel sheet whose corners sit on pixel centres and half pixels, so that many
  // edges and corners pass exactly through pixel centres; each triangle drawn alone, the counts
  // summed: every pixel centre strictly inside the sheet is drawn once, every one outside never.
  tc::PinholeView view = test_view();
  view.width = 64;
  view.height = 48;
  view.camera.cx = 10.0;
  view.camera.cy = 8.0;
  const double z = 2.0, px = z / view.camera.fx;  // metres per pixel at the sheet
  const int n = 8;  // cells of 5 x 4 pixels
  Mesh sheet = grid_quad(Eigen::Vector3d(0, 0, z), Eigen::Vector3d(5 * n * px, 0, 0), Eigen::Vector3d(0, 4 * n * px, 0), n);
  for (Eigen::Index i = 0; i < sheet.vertices.rows(); ++i) {  // shift inner corners by half pixels
    const int a = static_cast<int>(i) / (n + 1), b = static_cast<int>(i) % (n + 1);
    if (a > 0 && a < n && b > 0 && b < n) sheet.vertices.row(i) += Eigen::RowVector3d((a % 2) * 0.5 * px, (b % 3) * 0.5 * px, 0);
  }
  std::vector<int> count(static_cast<std::size_t>(view.width * view.height), 0);
  tc::DepthBuffer single(view, 1, 0.05);
  for (Eigen::Index k = 0; k < sheet.faces.rows(); ++k) {
    single.render(sheet.vertices, sheet.faces.row(k));
    for (int y = 0; y < view.height; ++y) {
      for (int x = 0; x < view.width; ++x) count[y * view.width + x] += single.triangle(x, y) >= 0;
    }
  }
  int inside = 0, wrong = 0;
  for (int y = 0; y < view.height; ++y) {
    for (int x = 0; x < view.width; ++x) {
      // The sheet covers pixels [10, 10 + 5n] x [8, 8 + 4n]; its border's pixel centres are on the edge.
      const bool strictly_inside = x > 10 && x < 10 + 5 * n && y > 8 && y < 8 + 4 * n;
      const bool outside = x < 10 || x > 10 + 5 * n || y < 8 || y > 8 + 4 * n;
      const int c = count[y * view.width + x];
      if (strictly_inside) {
        ++inside;
        wrong += c != 1;
      } else if (outside) {
        wrong += c != 0;
      } else {
        wrong += c > 1;
      }
    }
  }
  TC_CHECK(inside == (5 * n - 1) * (4 * n - 1));
  TC_CHECK(wrong == 0);
  // The whole sheet at once: the same pixels, no cracks.
  tc::DepthBuffer whole(view, 1, 0.05);
  whole.render(sheet.vertices, sheet.faces);
  int differ = 0;
  for (int y = 0; y < view.height; ++y) {
    for (int x = 0; x < view.width; ++x) differ += (whole.triangle(x, y) >= 0) != (count[y * view.width + x] > 0);
  }
  TC_CHECK(differ == 0);
}

TC_TEST(plane_depth_is_exact_at_every_downscale) {
  // Two triangles of a plane tilted 50 degrees: linear interpolation of z (not 1/z) across a
  // triangle this large would be off by centimetres.
  const tc::PinholeView view = test_view();
  const Eigen::Vector3d n = Eigen::AngleAxisd(50 * M_PI / 180, Eigen::Vector3d(0.6, 0.8, 0)).toRotationMatrix() *
                            Eigen::Vector3d(0, 0, -1);
  const Eigen::Vector3d p0(0, 0, 3);
  const Eigen::Vector3d e0 = n.unitOrthogonal(), e1 = n.cross(e0);
  const Mesh quad = grid_quad(p0 - 40 * e0 - 40 * e1, 80 * e0, 80 * e1, 1);
  const double d = n.dot(p0);
  for (int s : {1, 2, 3, 4}) {
    tc::DepthBuffer buffer(view, s, 0.05);
    buffer.render(quad.vertices, quad.faces);
    TC_CHECK(buffer.width() == (640 + s - 1) / s && buffer.height() == (480 + s - 1) / s);
    double worst = 0;
    int drawn = 0;
    for (int y = 0; y < buffer.height(); ++y) {
      for (int x = 0; x < buffer.width(); ++x) {
        if (buffer.triangle(x, y) < 0) continue;
        ++drawn;
        const double truth = ray_plane_depth(view, grid_centre(x, y, s), n, d);
        worst = std::max(worst, std::abs(buffer.depth(x, y) - truth) / truth);
      }
    }
    TC_CHECK(drawn == buffer.width() * buffer.height());  // the plane fills the view
    TC_CHECK_LE(worst, 2e-7);  // float storage of 1/z
  }
}

TC_TEST(near_plane_clips_triangles_behind_and_through_it) {
  // A floor 0.3 m below the camera from 5 m behind it to 10 m ahead, in 4 x 4 cells (the second
  // row of cells, z in [-1.25, 2.5], crosses the near plane and fills the image's bottom): the
  // pixels below the horizon see it at depth 0.3 f / (v - c_y), those above see nothing.
  const tc::PinholeView view = test_view();
  const double height = 0.3;
  const Mesh floor = grid_quad(Eigen::Vector3d(-8, height, -5), Eigen::Vector3d(16, 0, 0), Eigen::Vector3d(0, 0, 15), 4);
  for (double near : {0.05, 0.5}) {
    tc::DepthBuffer buffer(view, 1, near);
    buffer.render(floor.vertices, floor.faces);
    int holes = 0, wrong_depth = 0, above = 0;
    for (int y = 0; y < buffer.height(); ++y) {
      for (int x = 0; x < buffer.width(); ++x) {
        const Eigen::Vector2d u = grid_centre(x, y, 1);
        if (u[1] <= view.camera.cy) {
          above += buffer.triangle(x, y) >= 0;
          continue;
        }
        const double z = height * view.camera.fy / (u[1] - view.camera.cy);
        const double lateral = std::abs((u[0] - view.camera.cx) / view.camera.fx * z);
        if (z > 9.9 || lateral > 7.9) continue;  // near the floor's far and side borders
        if (buffer.triangle(x, y) < 0) {
          ++holes;
        } else if (std::abs(buffer.depth(x, y) - z) > 2e-6 * z) {
          ++wrong_depth;
        }
      }
    }
    TC_CHECK(above == 0);
    TC_CHECK(holes == 0);
    TC_CHECK(wrong_depth == 0);
  }
  // A triangle wholly behind the near plane draws nothing; a vertex nearer than it is not seen.
  RowMatrixX3d tri(3, 3);
  tri << -1, -1, 0.02, 1, -1, 0.02, 0, 1, 0.03;
  const RowMatrixX3i one = (RowMatrixX3i(1, 3) << 0, 1, 2).finished();
  tc::DepthBuffer buffer(view, 1, 0.05);
  buffer.render(tri, one);
  TC_CHECK(covered(buffer) == 0);
  const tc::VisibleVertices seen = tc::visible_vertices(tri, one, RowMatrixX3d(0, 3), view);
  TC_CHECK(seen.ids.empty());
  TC_CHECK(seen.sight[0] == tc::VertexSight::kBehind);
}

TC_TEST(buffer_does_not_depend_on_the_order_of_triangles) {
  // Two coincident spheres (every pixel of theirs a tie) and a third overlapping them, drawn in
  // the given and in the reversed face order: the same depths bit for bit, each tie won by the
  // smaller face id of the order given (the first copy, or in reverse the second), the rest alike.
  const Mesh a = icosphere(3, Eigen::Vector3d(0, 0, 2.5), 0.4);
  const Mesh scene = join(join(a, a), icosphere(3, Eigen::Vector3d(0.2, 0.1, 2.45), 0.3));
  const RowMatrixX3i reversed = scene.faces.colwise().reverse();
  const tc::PinholeView view = test_view();
  tc::DepthBuffer forward(view, 2, 0.05), backward(view, 2, 0.05), again(view, 2, 0.05);
  forward.render(scene.vertices, scene.faces);
  backward.render(scene.vertices, reversed);
  again.render(scene.vertices, scene.faces);
  const int f = static_cast<int>(scene.faces.rows()), na = static_cast<int>(a.faces.rows());
  int first = 0, third = 0, wrong = 0, repeat_differ = 0;
  for (int y = 0; y < forward.height(); ++y) {
    for (int x = 0; x < forward.width(); ++x) {
      const int t = forward.triangle(x, y), u = backward.triangle(x, y);
      const int u_given = u < 0 ? -1 : f - 1 - u;  // backward's face in the given numbering
      wrong += forward.inverse_depth(x, y) != backward.inverse_depth(x, y) || (t < 0) != (u < 0);
      if (t >= 0 && t < na) {
        ++first;
        wrong += u_given != t + na;
      } else if (t >= 2 * na) {
        ++third;
        wrong += u_given != t;
      } else if (t >= 0) {
        ++wrong;  // the second copy never wins a tie in the given order
      }
      repeat_differ += forward.inverse_depth(x, y) != again.inverse_depth(x, y) || t != again.triangle(x, y);
    }
  }
  TC_CHECK(first > 1000);
  TC_CHECK(third > 1000);
  TC_CHECK(wrong == 0);
  TC_CHECK(repeat_differ == 0);
}

TC_TEST(normals_are_computed_and_given_normals_are_used) {
  const Mesh sphere = icosphere(3, Eigen::Vector3d(0.1, 0, 2.0), 0.5);
  const RowMatrixX3d n = tc::vertex_normals(sphere.vertices, sphere.faces);
  double worst = 0;
  for (Eigen::Index i = 0; i < n.rows(); ++i) {
    const Eigen::Vector3d radial = (sphere.vertices.row(i) - Eigen::RowVector3d(0.1, 0, 2.0)).normalized().transpose();
    worst = std::max(worst, (n.row(i).transpose() - radial).norm());
  }
  TC_CHECK_LE(worst, 0.02);  // area weighting on an uneven icosphere
  const tc::PinholeView view = test_view();
  const tc::VisibleVertices own = tc::visible_vertices(sphere.vertices, sphere.faces, RowMatrixX3d(0, 3), view);
  const tc::VisibleVertices given = tc::visible_vertices(sphere.vertices, sphere.faces, n, view);
  TC_CHECK(own.ids == given.ids);
  // Normals turned inwards: the front faces away, the back is hidden.
  const RowMatrixX3d inward = -n;
  const tc::VisibleVertices flipped = tc::visible_vertices(sphere.vertices, sphere.faces, inward, view);
  TC_CHECK(flipped.ids.empty());
  TC_CHECK(!own.ids.empty());
}

TC_TEST(bad_input_is_refused_naming_the_argument) {
  const Mesh sphere = icosphere(1, Eigen::Vector3d(0, 0, 2), 0.3);
  const tc::PinholeView view = test_view();
  const RowMatrixX3d none(0, 3);
  RowMatrixX3d nan = sphere.vertices;
  nan(3, 1) = std::nan("");
  TC_CHECK_THROWS(tc::visible_vertices(nan, sphere.faces, none, view), std::invalid_argument, "vertices");
  RowMatrixX3i bad_faces = sphere.faces;
  bad_faces(2, 2) = static_cast<int>(sphere.vertices.rows());
  TC_CHECK_THROWS(tc::visible_vertices(sphere.vertices, bad_faces, none, view), std::invalid_argument, "faces");
  bad_faces(2, 2) = -1;
  TC_CHECK_THROWS(tc::visible_vertices(sphere.vertices, bad_faces, none, view), std::invalid_argument, "faces");
  TC_CHECK_THROWS(tc::visible_vertices(sphere.vertices, sphere.faces, RowMatrixX3d(3, 3), view), std::invalid_argument, "normals");
  RowMatrixX3d nan_normals = tc::vertex_normals(sphere.vertices, sphere.faces);
  nan_normals(0, 0) = std::nan("");
  TC_CHECK_THROWS(tc::visible_vertices(sphere.vertices, sphere.faces, nan_normals, view), std::invalid_argument, "normals");
  tc::PinholeView bad = view;
  bad.camera.fx = 0;
  TC_CHECK_THROWS(tc::visible_vertices(sphere.vertices, sphere.faces, none, bad), std::invalid_argument, "camera");
  bad = view;
  bad.camera.rotation(0, 1) = 0.5;
  TC_CHECK_THROWS(tc::visible_vertices(sphere.vertices, sphere.faces, none, bad), std::invalid_argument, "camera");
  bad = view;
  bad.width = 0;
  TC_CHECK_THROWS(tc::visible_vertices(sphere.vertices, sphere.faces, none, bad), std::invalid_argument, "camera");
  bad = view;
  bad.camera.translation[2] = std::numeric_limits<double>::infinity();
  TC_CHECK_THROWS(tc::DepthBuffer(bad, 1, 0.05), std::invalid_argument, "camera");
  TC_CHECK_THROWS(tc::DepthBuffer(view, 0, 0.05), std::invalid_argument, "downscale");
  TC_CHECK_THROWS(tc::DepthBuffer(view, 1, 0.0), std::invalid_argument, "near_m");
  const auto with = [&](auto change) {
    tc::VisibilityOptions o;
    change(o);
    return tc::visible_vertices(sphere.vertices, sphere.faces, none, view, o);
  };
  TC_CHECK_THROWS(with([](tc::VisibilityOptions& o) { o.downscale = 0; }), std::invalid_argument, "downscale");
  TC_CHECK_THROWS(with([](tc::VisibilityOptions& o) { o.near_m = -1; }), std::invalid_argument, "near_m");
  TC_CHECK_THROWS(with([](tc::VisibilityOptions& o) { o.image_margin_px = -1; }), std::invalid_argument, "image_margin_px");
  TC_CHECK_THROWS(with([](tc::VisibilityOptions& o) { o.min_facing_cos = 1; }), std::invalid_argument, "min_facing_cos");
  TC_CHECK_THROWS(with([](tc::VisibilityOptions& o) { o.depth_tolerance_m = std::nan(""); }), std::invalid_argument,
                  "depth_tolerance_m");
  TC_CHECK_THROWS(with([](tc::VisibilityOptions& o) { o.depth_tolerance_pixels = -2; }), std::invalid_argument,
                  "depth_tolerance_pixels");
  TC_CHECK_THROWS(with([](tc::VisibilityOptions& o) { o.rim_px = -1; }), std::invalid_argument, "rim_px");
  TC_CHECK_THROWS(with([](tc::VisibilityOptions& o) { o.depth_jump_m = 0; }), std::invalid_argument, "depth_jump_m");
}
