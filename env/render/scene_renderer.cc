#include "env/render/scene_renderer.h"

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <cmath>
#include <iterator>
#include <limits>
#include <map>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "env/render/egl_context.h"

namespace cleanarena::render {
namespace {

const char* kLitVertexShader = R"(#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in mat4 model;   // locations 2-5
layout(location = 6) in vec3 albedo_in;
layout(location = 7) in uint label_in;
layout(location = 8) in vec4 finish_in;  // gloss, shininess, roughness, relief size (m)
uniform mat4 view_projection;
uniform vec4 clip_planes[4];  // scene.h's FlatClip: inside where every dot(plane, (p, 1)) >= 0
out float gl_ClipDistance[4];   // against this draw's planes (none outside but for flat meshes)
out vec3 world_normal;
out vec3 world_pos;
out vec3 albedo;
flat out uint label;
flat out vec4 finish;
void main() {
  world_normal = transpose(inverse(mat3(model))) * normal;
  albedo = albedo_in;
  label = label_in;
  finish = finish_in;
  vec4 p = model * vec4(position, 1.0);
  world_pos = p.xyz;
  for (int i = 0; i < 4; ++i) gl_ClipDistance[i] = dot(clip_planes[i], p);
  gl_Position = view_projection * p;
})";

// Instanced: every primitive of one mesh type is one instance (model matrix, albedo, label,
// finish), so a frame is a handful of draw calls however many bodies it shows. Two programs:
// the plain one (ambient + diffuse · n·l) for scenes with neither finishes nor shadows, and
// the lit one below — a scene without them costs what it did before they existed.
const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in mat4 model;   // locations 2-5
layout(location = 6) in vec3 albedo_in;
layout(location = 7) in uint label_in;
uniform mat4 view_projection;
uniform vec4 clip_planes[4];  // scene.h's FlatClip: inside where every dot(plane, (p, 1)) >= 0
out float gl_ClipDistance[4];   // against this draw's planes (none outside but for flat meshes)
out vec3 world_normal;
out vec3 albedo;
flat out uint label;
void main() {
  world_normal = transpose(inverse(mat3(model))) * normal;
  albedo = albedo_in;
  label = label_in;
  vec4 p = model * vec4(position, 1.0);
  for (int i = 0; i < 4; ++i) gl_ClipDistance[i] = dot(clip_planes[i], p);
  gl_Position = view_projection * p;
})";

const char* kFragmentShader = R"(#version 330 core
in vec3 world_normal;
in vec3 albedo;
flat in uint label;
uniform vec3 light_dir;
uniform float ambient;
uniform float diffuse;
layout(location = 0) out vec4 color;
layout(location = 1) out uint segmentation;
void main() {
  vec3 n = normalize(world_normal);
  color = vec4(albedo * (ambient + diffuse * max(dot(n, light_dir), 0.0)), 1.0);
  segmentation = label;
})";

// The lighting of scene.h: ambient + diffuse · n·l · lit, plus a Blinn-Phong highlight; the
// normal tilted by a smooth random vector field (trilinear value noise of random vectors on a
// lattice of the relief size, fixed in B) for a rough finish; lit from the shadow map.
const char* kLitFragmentShader = R"(#version 330 core
in vec3 world_normal;
in vec3 world_pos;
in vec3 albedo;
flat in uint label;
flat in vec4 finish;
uniform vec3 light_dir;
uniform float ambient;
uniform float diffuse;
uniform vec3 eye;
uniform int use_shadows;
uniform mat4 light_view_projection;
uniform sampler2DShadow shadow_map;
layout(location = 0) out vec4 color;
layout(location = 1) out uint segmentation;
vec3 hash3(vec3 p) {
  p = fract(p * vec3(0.1031, 0.1030, 0.0973));
  p += dot(p, p.yxz + 33.33);
  return fract((p.xxy + p.yxx) * p.zyx) * 2.0 - 1.0;
}
vec3 relief(vec3 p) {
  vec3 i = floor(p), f = fract(p);
  vec3 u = f * f * (3.0 - 2.0 * f);
  return mix(mix(mix(hash3(i), hash3(i + vec3(1, 0, 0)), u.x),
                 mix(hash3(i + vec3(0, 1, 0)), hash3(i + vec3(1, 1, 0)), u.x), u.y),
             mix(mix(hash3(i + vec3(0, 0, 1)), hash3(i + vec3(1, 0, 1)), u.x),
                 mix(hash3(i + vec3(0, 1, 1)), hash3(i + vec3(1, 1, 1)), u.x), u.y), u.z);
}
void main() {
  vec3 n = normalize(world_normal);
  if (finish.z > 0.0) {
    vec3 g = relief(world_pos / finish.w);
    g -= dot(g, n) * n;  // in the surface's plane
    n = normalize(n + (2.0 * finish.z) * g);  // the field's tangential rms is about 1/2
  }
  float lit = 1.0;
  if (use_shadows != 0) {
    vec4 q = light_view_projection * vec4(world_pos, 1.0);
    vec3 s = q.xyz / q.w * 0.5 + 0.5;
    if (all(greaterThan(s, vec3(0.0))) && all(lessThan(s, vec3(1.0)))) lit = texture(shadow_map, s);
  }
  vec3 c = albedo * (ambient + diffuse * max(dot(n, light_dir), 0.0) * lit);
  if (finish.x > 0.0) {
    vec3 h = normalize(light_dir + normalize(eye - world_pos));
    c += vec3(finish.x * pow(max(dot(n, h), 0.0), finish.y) * lit);
  }
  color = vec4(c, 1.0);
  segmentation = label;
})";

// The shadow map's pass: depth from the light only.
const char* kShadowVertexShader = R"(#version 330 core
layout(location = 0) in vec3 position;
layout(location = 2) in mat4 model;
uniform mat4 view_projection;
uniform vec4 clip_planes[4];  // scene.h's FlatClip: inside where every dot(plane, (p, 1)) >= 0
out float gl_ClipDistance[4];   // against this draw's planes (none outside but for flat meshes)
void main() {
  vec4 p = model * vec4(position, 1.0);
  for (int i = 0; i < 4; ++i) gl_ClipDistance[i] = dot(clip_planes[i], p);
  gl_Position = view_projection * p;
})";
const char* kShadowFragmentShader = R"(#version 330 core
void main() {})";

constexpr int kShadowMapSize = 2048;
// Capsule meshes a renderer keeps between frames (one per debris shape it has drawn: a scenario
// has a few); beyond, they are made anew at the next frame.
constexpr size_t kMaxCapsuleShapes = 64;

GLuint Compile(GLenum type, const char* source) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &source, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("GL shader: ") + log);
  }
  return s;
}

GLuint Link(const char* vertex, const char* fragment) {
  const GLuint program = glCreateProgram();
  glAttachShader(program, Compile(GL_VERTEX_SHADER, vertex));
  glAttachShader(program, Compile(GL_FRAGMENT_SHADER, fragment));
  glLinkProgram(program);
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) throw std::runtime_error("GL: shader program does not link");
  return program;
}

// An orthographic view along -l that holds every primitive's bounding sphere: the shadow map's
// clip transform (OpenGL's [-1, 1] cube).
Eigen::Matrix4f LightViewProjection(const Scene& scene) {
  const Eigen::Vector3f l = scene.light.direction_B.normalized();
  const Eigen::Vector3f helper = std::abs(l.z()) < 0.9f ? Eigen::Vector3f::UnitZ() : Eigen::Vector3f::UnitX();
  const Eigen::Vector3f x = helper.cross(l).normalized(), y = l.cross(x);
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max()), hi = -lo;
  for (const Primitive& p : scene.primitives) {
    const Eigen::Vector3f c = p.X_BP.translation().cast<float>();
    const float r = static_cast<float>(p.size.norm());  // at least the half-diagonal of any shape
    const Eigen::Vector3f q(x.dot(c), y.dot(c), l.dot(c));
    lo = lo.cwiseMin(q - Eigen::Vector3f::Constant(r));
    hi = hi.cwiseMax(q + Eigen::Vector3f::Constant(r));
  }
  if (scene.primitives.empty()) lo = -Eigen::Vector3f::Ones(), hi = Eigen::Vector3f::Ones();
  Eigen::Matrix4f view = Eigen::Matrix4f::Identity();
  view.block<1, 3>(0, 0) = x.transpose();
  view.block<1, 3>(1, 0) = y.transpose();
  view.block<1, 3>(2, 0) = -l.transpose();  // looking along -l: nearer the light, smaller depth
  Eigen::Matrix4f ortho = Eigen::Matrix4f::Identity();
  const Eigen::Vector3f size = (hi - lo).cwiseMax(Eigen::Vector3f::Constant(1e-3f));
  // x, y: [lo, hi] -> [-1, 1]; view z = -l·p in [-hi.z, -lo.z] -> depth [-1, 1]
  ortho(0, 0) = 2 / size.x();
  ortho(0, 3) = -(hi.x() + lo.x()) / size.x();
  ortho(1, 1) = 2 / size.y();
  ortho(1, 3) = -(hi.y() + lo.y()) / size.y();
  ortho(2, 2) = 2 / size.z();
  ortho(2, 3) = (hi.z() + lo.z()) / size.z();
  return ortho * view;
}

struct Instance {
  float model[16];  // column-major
  float albedo[3];
  uint32_t label;
  float finish[4];  // gloss, shininess, roughness, relief size (m)
};

struct Mesh {
  GLuint vao = 0, vbo = 0, ibo = 0, instance_vbo = 0;
  GLsizei indices = 0;  // three per triangle, into the mesh's distinct vertices
  // a closed surface wound counter-clockwise seen from outside: its back faces are always
  // behind its front faces, so they are culled (the same frame, fewer triangles rasterised)
  bool closed = false;
  bool flat = false;  // paint on a surface (discs, quads): clipped to the scene's FlatClip
  std::vector<Instance> instances;  // this frame's
};

// The FlatClip's four planes in B (inside: dot(plane, (p, 1)) >= 0), as the vertex shaders'
// clip_planes; the rasteriser clips a flat primitive's triangles to them, exactly (they are
// linear), without a discard in the fragment shader (which would cost every draw its early
// depth test).
std::array<Eigen::Vector4f, 4> ClipPlanes(const FlatClip& clip) {
  if (!clip.enabled) return {Eigen::Vector4f(0, 0, 0, 1), Eigen::Vector4f(0, 0, 0, 1), Eigen::Vector4f(0, 0, 0, 1), Eigen::Vector4f(0, 0, 0, 1)};
  const Eigen::Vector3d o = clip.X_BR.translation(), ex = clip.X_BR.linear().col(0), ey = clip.X_BR.linear().col(1);
  const double hx = clip.half_size_m.x(), hy = clip.half_size_m.y();
  auto plane = [](const Eigen::Vector3d& n, double d) {
    return Eigen::Vector4f(static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z()), static_cast<float>(d));
  };
  return {plane(-ex, hx + ex.dot(o)), plane(ex, hx - ex.dot(o)), plane(-ey, hy + ey.dot(o)), plane(ey, hy - ey.dot(o))};
}

// The clip planes of one draw (the program's clip_planes uniform): the FlatClip's for a flat
// mesh, planes every point is inside of (0·p + 1) for any other. (Mesa's llvmpipe clipped by
// the shaders' distances though GL_CLIP_DISTANCEi were disabled, here: they stay enabled, and each
// draw sets its planes.)
void SetClipPlanes(GLint location, const std::array<Eigen::Vector4f, 4>& flat_planes, const Mesh& m) {
  static const std::array<Eigen::Vector4f, 4> kNone = ClipPlanes(FlatClip{});
  glUniform4fv(location, 4, (m.flat ? flat_planes : kNone)[0].data());
}

// GL's four clip distances, on for a frame's draws
void EnableClip(bool on) {
  for (GLenum i = 0; i < 4; ++i) on ? glEnable(GL_CLIP_DISTANCE0 + i) : glDisable(GL_CLIP_DISTANCE0 + i);
}

// Interleaved position + normal triangles.
using Triangles = std::vector<float>;

void Add(Triangles& t, const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
  t.insert(t.end(), {p.x(), p.y(), p.z(), n.x(), n.y(), n.z()});
}

Triangles UnitBox() {  // [-0.5, 0.5]^3
  Triangles t;
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign : {-1, 1}) {
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[axis] = static_cast<float>(sign);
      const Eigen::Vector3f u = Eigen::Vector3f::Unit((axis + 1) % 3) * 0.5f;
      const Eigen::Vector3f v = Eigen::Vector3f::Unit((axis + 2) % 3) * 0.5f * static_cast<float>(sign);
      const Eigen::Vector3f c = n * 0.5f;
      const Eigen::Vector3f q[4] = {c - u - v, c + u - v, c + u + v, c - u + v};
      for (int i : {0, 1, 2, 0, 2, 3}) Add(t, q[i], n);
    }
  }
  return t;
}

Triangles UnitCylinder(int segments = 12) {  // radius 1, z in [-0.5, 0.5]
  Triangles t;
  for (int i = 0; i < segments; ++i) {
    const float a0 = 2.0f * std::numbers::pi_v<float> * i / segments;
    const float a1 = 2.0f * std::numbers::pi_v<float> * (i + 1) / segments;
    const Eigen::Vector3f r0(std::cos(a0), std::sin(a0), 0), r1(std::cos(a1), std::sin(a1), 0);
    const Eigen::Vector3f up(0, 0, 0.5f);
    for (const auto& [p, n] : std::array<std::pair<Eigen::Vector3f, Eigen::Vector3f>, 6>{
             {{r0 - up, r0}, {r1 - up, r1}, {r1 + up, r1}, {r0 - up, r0}, {r1 + up, r1}, {r0 + up, r0}}}) {
      Add(t, p, n);
    }
    Add(t, up, Eigen::Vector3f::UnitZ());
    Add(t, r0 + up, Eigen::Vector3f::UnitZ());
    Add(t, r1 + up, Eigen::Vector3f::UnitZ());
    Add(t, -up, -Eigen::Vector3f::UnitZ());
    Add(t, r1 - up, -Eigen::Vector3f::UnitZ());
    Add(t, r0 - up, -Eigen::Vector3f::UnitZ());
  }
  return t;
}

Triangles UnitSphere(int stacks = 5, int slices = 8) {  // radius 1
  Triangles t;
  auto point = [&](int i, int j) {
    const float th = std::numbers::pi_v<float> * i / stacks;
    const float ph = 2.0f * std::numbers::pi_v<float> * j / slices;
    return Eigen::Vector3f(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
  };
  for (int i = 0; i < stacks; ++i) {
    for (int j = 0; j < slices; ++j) {
      const Eigen::Vector3f a = point(i, j), b = point(i + 1, j), c = point(i + 1, j + 1), d = point(i, j + 1);
      for (const Eigen::Vector3f& p : {a, b, c, a, c, d}) Add(t, p, p);
    }
  }
  return t;
}

// A debris capsule of radius 1 along x, its body from x = -h to h, its ends hemispheres, as one
// closed surface whose rings share their vertices (the body's rims are the ends' equators): no
// seam a pixel could see through. Coarse on purpose, 8 sides and two bands an end: a bean is a
// few pixels across (its ends were two full spheres of 64 triangles each, half inside the body;
// now 72 triangles the capsule).
Triangles UnitCapsule(float h, int bands = 2, int sides = 8) {
  std::vector<Eigen::Vector2f> around(static_cast<size_t>(sides) + 1);
  for (int j = 0; j <= sides; ++j) {
    const float ph = 2.0f * std::numbers::pi_v<float> * static_cast<float>(j % sides) / static_cast<float>(sides);
    around[static_cast<size_t>(j)] = Eigen::Vector2f(std::cos(ph), std::sin(ph));
  }
  // rings from the +x pole to the -x pole: (x of the centre of its sphere, polar angle)
  struct Ring {
    float centre, th;
  };
  std::vector<Ring> rings;
  for (int i = 0; i <= bands; ++i) rings.push_back({h, 0.5f * std::numbers::pi_v<float> * static_cast<float>(i) / static_cast<float>(bands)});
  for (int i = bands; i >= 0; --i) rings.push_back({-h, std::numbers::pi_v<float> - 0.5f * std::numbers::pi_v<float> * static_cast<float>(i) / static_cast<float>(bands)});
  auto vertex = [&](const Ring& r, int j, Eigen::Vector3f& p, Eigen::Vector3f& n) {
    const float s = r.th == 0.0f || r.th == std::numbers::pi_v<float> ? 0.0f : std::sin(r.th);
    const float c = r.th == 0.5f * std::numbers::pi_v<float> ? 0.0f : std::cos(r.th);
    const Eigen::Vector2f& a = around[static_cast<size_t>(j)];
    n = Eigen::Vector3f(c, s * a.x(), s * a.y());
    p = n + Eigen::Vector3f(r.centre, 0, 0);
  };
  Triangles t;
  for (size_t i = 0; i + 1 < rings.size(); ++i) {
    for (int j = 0; j < sides; ++j) {
      Eigen::Vector3f p[4], n[4];
      vertex(rings[i], j, p[0], n[0]);
      vertex(rings[i + 1], j, p[1], n[1]);
      vertex(rings[i + 1], j + 1, p[2], n[2]);
      vertex(rings[i], j + 1, p[3], n[3]);
      for (int k : {0, 1, 2, 0, 2, 3}) Add(t, p[k], n[k]);  // counter-clockwise seen from outside
    }
  }
  return t;
}

Triangles UnitDisc(int segments = 24) {  // radius 1 in the xy plane, facing +z
  Triangles t;
  for (int i = 0; i < segments; ++i) {
    const float a0 = 2.0f * std::numbers::pi_v<float> * i / segments;
    const float a1 = 2.0f * std::numbers::pi_v<float> * (i + 1) / segments;
    Add(t, Eigen::Vector3f::Zero(), Eigen::Vector3f::UnitZ());
    Add(t, Eigen::Vector3f(std::cos(a0), std::sin(a0), 0), Eigen::Vector3f::UnitZ());
    Add(t, Eigen::Vector3f(std::cos(a1), std::sin(a1), 0), Eigen::Vector3f::UnitZ());
  }
  return t;
}

Triangles UnitQuad() {  // [-0.5, 0.5]^2, facing +z
  Triangles t;
  const Eigen::Vector3f q[4] = {{-0.5f, -0.5f, 0}, {0.5f, -0.5f, 0}, {0.5f, 0.5f, 0}, {-0.5f, 0.5f, 0}};
  for (int i : {0, 1, 2, 0, 2, 3}) Add(t, q[i], Eigen::Vector3f::UnitZ());
  return t;
}

void Cull(const Mesh& m, bool cull_back_faces) {
  if (m.closed && cull_back_faces) {
    glEnable(GL_CULL_FACE);
  } else {
    glDisable(GL_CULL_FACE);
  }
}

// The triangles as distinct vertices (bit for bit: the same floats, so each corner is shaded as
// before) and an index per corner, in the same order: llvmpipe shades a vertex the triangles
// share once instead of once per corner (a sphere's 240 corners are 54 vertices), and the
// triangles, their order and their corners' values are unchanged — the same pixels.
struct Indexed {
  std::vector<float> vertices;  // interleaved position + normal
  std::vector<uint32_t> indices;
};
Indexed Index(const Triangles& t) {
  Indexed out;
  std::map<std::array<uint32_t, 6>, uint32_t> seen;
  for (size_t tri = 0; tri + 18 <= t.size(); tri += 18) {
    // a triangle two of whose corners lie at the same point (a sphere's at its poles) has no
    // area: it covers no pixel, and drawing it only costs the rasteriser its setup
    auto same = [&](size_t a, size_t b) {
      return t[tri + a * 6] == t[tri + b * 6] && t[tri + a * 6 + 1] == t[tri + b * 6 + 1] && t[tri + a * 6 + 2] == t[tri + b * 6 + 2];
    };
    if (same(0, 1) || same(1, 2) || same(0, 2)) continue;
    for (size_t at = tri; at < tri + 18; at += 6) {
      std::array<uint32_t, 6> bits;
      std::memcpy(bits.data(), &t[at], sizeof(bits));
      const auto [it, fresh] = seen.try_emplace(bits, static_cast<uint32_t>(out.vertices.size() / 6));
      if (fresh) out.vertices.insert(out.vertices.end(), t.begin() + static_cast<std::ptrdiff_t>(at), t.begin() + static_cast<std::ptrdiff_t>(at + 6));
      out.indices.push_back(it->second);
    }
  }
  return out;
}

void Release(Mesh& m) {
  glDeleteVertexArrays(1, &m.vao);
  const GLuint buffers[3] = {m.vbo, m.ibo, m.instance_vbo};
  glDeleteBuffers(3, buffers);
  m = Mesh{};
}

Mesh Upload(const Triangles& t) {
  Mesh m;
  const Indexed indexed = Index(t);
  glGenVertexArrays(1, &m.vao);
  glGenBuffers(1, &m.vbo);
  glBindVertexArray(m.vao);
  glBindBuffer(GL_ARRAY_BUFFER, m.vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(indexed.vertices.size() * sizeof(float)), indexed.vertices.data(),
               GL_STATIC_DRAW);
  glGenBuffers(1, &m.ibo);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ibo);  // part of the vertex array's state
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(indexed.indices.size() * sizeof(uint32_t)),
               indexed.indices.data(), GL_STATIC_DRAW);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
  glEnableVertexAttribArray(1);
  m.indices = static_cast<GLsizei>(indexed.indices.size());
  glGenBuffers(1, &m.instance_vbo);
  glBindBuffer(GL_ARRAY_BUFFER, m.instance_vbo);
  for (int c = 0; c < 4; ++c) {
    glVertexAttribPointer(2 + c, 4, GL_FLOAT, GL_FALSE, sizeof(Instance),
                          reinterpret_cast<void*>(offsetof(Instance, model) + c * 4 * sizeof(float)));
    glEnableVertexAttribArray(2 + c);
    glVertexAttribDivisor(2 + c, 1);
  }
  glVertexAttribPointer(6, 3, GL_FLOAT, GL_FALSE, sizeof(Instance), reinterpret_cast<void*>(offsetof(Instance, albedo)));
  glEnableVertexAttribArray(6);
  glVertexAttribDivisor(6, 1);
  glVertexAttribIPointer(7, 1, GL_UNSIGNED_INT, sizeof(Instance), reinterpret_cast<void*>(offsetof(Instance, label)));
  glEnableVertexAttribArray(7);
  glVertexAttribDivisor(7, 1);
  glVertexAttribPointer(8, 4, GL_FLOAT, GL_FALSE, sizeof(Instance), reinterpret_cast<void*>(offsetof(Instance, finish)));
  glEnableVertexAttribArray(8);
  glVertexAttribDivisor(8, 1);
  return m;
}

// OpenGL clip matrix for a pinhole camera (C: x right, y down, z forward).
Eigen::Matrix4f Projection(const CameraModel& cam) {
  const auto& k = cam.intrinsics;
  const double n = cam.near_m, f = cam.far_m, w = k.width, h = k.height;
  Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
  // x_ndc = (2 fx x / z + 2 cx - w) / w, y_ndc = -(2 fy y / z + 2 cy - h) / h (GL's y is up)
  P(0, 0) = 2 * k.fx / w;
  P(0, 2) = (2 * k.cx - w) / w;
  P(1, 1) = -2 * k.fy / h;
  P(1, 2) = -(2 * k.cy - h) / h;
  P(2, 2) = (f + n) / (f - n);
  P(2, 3) = -2 * f * n / (f - n);
  P(3, 2) = 1;
  return P.cast<float>();
}

}  // namespace

struct SceneRenderer::Impl {
  EglContext context;
  bool cull_back_faces = true;  // set_cull_back_faces
  struct Program {
    GLuint id = 0;
    GLint vp = -1, light = -1, ambient = -1, diffuse = -1, eye = -1, use_shadows = -1, light_vp = -1, shadow_map = -1,
          clip_planes = -1;
    void Make(const char* vertex, const char* fragment) {
      id = Link(vertex, fragment);
      vp = glGetUniformLocation(id, "view_projection");
      light = glGetUniformLocation(id, "light_dir");
      ambient = glGetUniformLocation(id, "ambient");
      diffuse = glGetUniformLocation(id, "diffuse");
      eye = glGetUniformLocation(id, "eye");  // -1 where a program has none: its glUniform is a no-op
      use_shadows = glGetUniformLocation(id, "use_shadows");
      light_vp = glGetUniformLocation(id, "light_view_projection");
      shadow_map = glGetUniformLocation(id, "shadow_map");
      clip_planes = glGetUniformLocation(id, "clip_planes");
    }
  };
  Program plain, lit;
  GLuint shadow_program = 0;
  GLint u_shadow_vp = -1, u_shadow_clip_planes = -1;
  GLuint shadow_fbo = 0, shadow_texture = 0;  // made at the first frame with shadows
  Mesh box, cylinder, sphere, disc, quad;
  // debris capsules, one mesh per shape (half body over radius, as a float's bits): made at the
  // first frame that shows the shape, uploaded once
  std::map<uint32_t, Mesh> capsules;
  Mesh& Capsule(double half_body_over_radius) {
    const float h = static_cast<float>(half_body_over_radius);
    uint32_t key;
    std::memcpy(&key, &h, sizeof key);
    auto it = capsules.find(key);
    if (it == capsules.end()) {
      it = capsules.emplace(key, Upload(UnitCapsule(h))).first;
      it->second.closed = true;
    }
    return it->second;
  }
  GLuint fbo = 0, color_rb = 0, label_rb = 0, depth_rb = 0;
  int width = 0, height = 0;
  std::vector<uint8_t> rgb_buffer;
  std::vector<float> depth_buffer;
  std::vector<uint8_t> label_buffer;

  void Resize(int w, int h) {
    if (w == width && h == height) return;
    if (!(w >= 1 && h >= 1 && w <= 8192 && h <= 8192)) {
      throw std::invalid_argument("camera size = " + std::to_string(w) + "x" + std::to_string(h) +
                                  ": must be in [1, 8192] pixels a side");
    }
    if (fbo) {
      glDeleteFramebuffers(1, &fbo);
      GLuint rbs[3] = {color_rb, label_rb, depth_rb};
      glDeleteRenderbuffers(3, rbs);
    }
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    auto make_rb = [&](GLenum format, GLenum attachment) {
      GLuint rb;
      glGenRenderbuffers(1, &rb);
      glBindRenderbuffer(GL_RENDERBUFFER, rb);
      glRenderbufferStorage(GL_RENDERBUFFER, format, w, h);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, attachment, GL_RENDERBUFFER, rb);
      return rb;
    };
    color_rb = make_rb(GL_RGBA8, GL_COLOR_ATTACHMENT0);
    label_rb = make_rb(GL_R8UI, GL_COLOR_ATTACHMENT1);
    depth_rb = make_rb(GL_DEPTH_COMPONENT32F, GL_DEPTH_ATTACHMENT);
    const GLenum buffers[2] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    glDrawBuffers(2, buffers);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
      throw std::runtime_error("GL: incomplete framebuffer");
    }
    width = w;
    height = h;
  }

  // The shadow map's texture and framebuffer, made once: the lit program's sampler always has
  // a depth texture behind it (a sampler whose texture type does not match is an error some
  // drivers check at every draw, sampled or not).
  void EnsureShadowMap() {
    if (!shadow_fbo) {
      glGenTextures(1, &shadow_texture);
      glBindTexture(GL_TEXTURE_2D, shadow_texture);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT32F, kShadowMapSize, kShadowMapSize, 0, GL_DEPTH_COMPONENT,
                   GL_FLOAT, nullptr);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);  // 2x2 comparisons, blended
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_FUNC, GL_LEQUAL);
      glGenFramebuffers(1, &shadow_fbo);
      glBindFramebuffer(GL_FRAMEBUFFER, shadow_fbo);
      glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_TEXTURE_2D, shadow_texture, 0);
      glDrawBuffer(GL_NONE);
      glReadBuffer(GL_NONE);
      if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
        throw std::runtime_error("GL: incomplete shadow framebuffer");
      }
    }
  }

  // The depth from the light of every primitive into the shadow map (instances uploaded; flat
  // meshes clipped to flat_planes, ClipPlanes).
  void ShadowPass(const Eigen::Matrix4f& light_vp, const std::array<Eigen::Vector4f, 4>& flat_planes, Mesh* const* meshes,
                  size_t count) {
    EnsureShadowMap();
    glBindFramebuffer(GL_FRAMEBUFFER, shadow_fbo);
    glViewport(0, 0, kShadowMapSize, kShadowMapSize);
    const float one = 1.0f;
    glClearBufferfv(GL_DEPTH, 0, &one);
    glUseProgram(shadow_program);
    glUniformMatrix4fv(u_shadow_vp, 1, GL_FALSE, light_vp.data());
    EnableClip(true);
    glEnable(GL_POLYGON_OFFSET_FILL);
    glPolygonOffset(2.0f, 4.0f);  // against self-shadowing (acne) of the lit faces
    glDepthFunc(GL_LESS);
    // every face, as the light sees it: culling the faces turned from the light would move the
    // shadow's edges by a pixel here and there (the offset above is a face's own)
    glDisable(GL_CULL_FACE);
    for (size_t i = 0; i < count; ++i) {
      Mesh* m = meshes[i];
      if (m->instances.empty()) continue;
      SetClipPlanes(u_shadow_clip_planes, flat_planes, *m);
      glBindVertexArray(m->vao);
      glDrawElementsInstanced(GL_TRIANGLES, m->indices, GL_UNSIGNED_INT, nullptr, static_cast<GLsizei>(m->instances.size()));
    }
    EnableClip(false);
    glDisable(GL_POLYGON_OFFSET_FILL);
  }

  void Clear(const Eigen::Vector3f& background) {
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glViewport(0, 0, width, height);
    const float c[4] = {background.x(), background.y(), background.z(), 1.0f};
    glClearBufferfv(GL_COLOR, 0, c);
    const GLuint zero[4] = {0, 0, 0, 0};
    glClearBufferuiv(GL_COLOR, 1, zero);
    const float one = 1.0f;
    glClearBufferfv(GL_DEPTH, 0, &one);
  }

  /// Draws the scene into the framebuffer (shade: the light's shadow pass too; the geometry, the
  /// program and so the labels and depth are the same either way). The context must be current.
  void Draw(const Scene& scene, const CameraModel& camera, bool shade);

  void ReadLabels(core::Image<uint8_t>& labels) {
    const size_t pixels = static_cast<size_t>(width) * static_cast<size_t>(height);
    label_buffer.resize(pixels);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadBuffer(GL_COLOR_ATTACHMENT1);
    glReadPixels(0, 0, width, height, GL_RED_INTEGER, GL_UNSIGNED_BYTE, label_buffer.data());
    labels.width = width;
    labels.height = height;
    labels.channels = 1;
    labels.data.resize(pixels);
    const size_t w = static_cast<size_t>(width);
    for (int row = 0; row < height; ++row) {  // bottom-up to top-down (GL is bottom-up)
      std::copy_n(&label_buffer[static_cast<size_t>(height - 1 - row) * w], w, &labels.data[static_cast<size_t>(row) * w]);
    }
  }

  void ReadBack(const CameraModel& cam, RenderOutput& out) {
    const size_t pixels = static_cast<size_t>(width) * static_cast<size_t>(height);
    rgb_buffer.resize(pixels * 3);
    depth_buffer.resize(pixels);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE, rgb_buffer.data());
    ReadLabels(out.labels);
    glReadPixels(0, 0, width, height, GL_DEPTH_COMPONENT, GL_FLOAT, depth_buffer.data());
    out.rgb.width = out.depth.width = width;
    out.rgb.height = out.depth.height = height;
    out.rgb.channels = 3;
    out.depth.channels = 1;
    out.rgb.data.resize(pixels * 3);
    out.depth.data.resize(pixels);
    const double n = cam.near_m, f = cam.far_m;
    // row by row, bottom-up to top-down (GL is bottom-up), each buffer in a loop of its own
    // (plain copies and a branch-free depth loop the compiler vectorises; the same arithmetic)
    const size_t w = static_cast<size_t>(width);
    for (int row = 0; row < height; ++row) {
      const size_t src = static_cast<size_t>(height - 1 - row) * w, dst = static_cast<size_t>(row) * w;
      std::copy_n(&rgb_buffer[src * 3], w * 3, &out.rgb.data[dst * 3]);
      const float* zs = &depth_buffer[src];
      float* depth = &out.depth.data[dst];
      for (size_t col = 0; col < w; ++col) {
        const float z = zs[col];
        // window depth -> distance along the optical axis (0 where nothing was drawn)
        const float metres = static_cast<float>(2 * f * n / (f + n - (2.0 * z - 1.0) * (f - n)));
        depth[col] = z >= 1.0f ? 0.0f : metres;
      }
    }
  }
};

SceneRenderer::SceneRenderer() : impl_(std::make_unique<Impl>()) {
  Impl& r = *impl_;
  r.plain.Make(kVertexShader, kFragmentShader);
  r.lit.Make(kLitVertexShader, kLitFragmentShader);
  r.shadow_program = Link(kShadowVertexShader, kShadowFragmentShader);
  r.u_shadow_vp = glGetUniformLocation(r.shadow_program, "view_projection");
  r.u_shadow_clip_planes = glGetUniformLocation(r.shadow_program, "clip_planes");
  r.box = Upload(UnitBox());
  r.cylinder = Upload(UnitCylinder());
  r.sphere = Upload(UnitSphere());
  r.box.closed = r.cylinder.closed = r.sphere.closed = true;
  r.disc = Upload(UnitDisc());
  r.quad = Upload(UnitQuad());
  r.disc.flat = r.quad.flat = true;
  r.context.Release();  // the first frame may be rendered on another thread (a server's pool)
}

SceneRenderer::~SceneRenderer() = default;

void SceneRenderer::set_cull_back_faces(bool cull) { impl_->cull_back_faces = cull; }

const std::string& SceneRenderer::renderer_name() const { return impl_->context.renderer(); }
const std::string& SceneRenderer::platform() const { return impl_->context.platform(); }

void SceneRenderer::ClearAndRead(const CameraModel& camera, RenderOutput& out) {
  const EglContext::Current current(impl_->context);
  impl_->Resize(camera.intrinsics.width, camera.intrinsics.height);
  impl_->Clear(Eigen::Vector3f::Zero());
  impl_->ReadBack(camera, out);
}

void SceneRenderer::Render(const Scene& scene, const CameraModel& camera, RenderOutput& out) {
  // released at the end however Render ends: requests of one session may come on different
  // threads (gRPC)
  const EglContext::Current current(impl_->context);
  impl_->Draw(scene, camera, true);
  impl_->ReadBack(camera, out);
}

void SceneRenderer::RenderLabels(const Scene& scene, const CameraModel& camera, core::Image<uint8_t>& labels) {
  const EglContext::Current current(impl_->context);
  impl_->Draw(scene, camera, false);
  impl_->ReadLabels(labels);
}

void SceneRenderer::Impl::Draw(const Scene& scene, const CameraModel& camera, bool shade) {
  Impl& r = *this;
  r.Resize(camera.intrinsics.width, camera.intrinsics.height);
  glEnable(GL_DEPTH_TEST);
  glCullFace(GL_BACK);
  glFrontFace(GL_CCW);
  for (Mesh* m : {&r.box, &r.cylinder, &r.sphere, &r.disc, &r.quad}) m->instances.clear();
  if (r.capsules.size() > kMaxCapsuleShapes) {  // a renderer that has drawn many scenarios' debris
    for (auto& [shape, m] : r.capsules) Release(m);
    r.capsules.clear();
  }
  for (auto& [shape, m] : r.capsules) m.instances.clear();
  auto add = [](Mesh& mesh, const Eigen::Isometry3d& X_BP, const Eigen::Vector3d& scale, const Primitive& p) {
    Eigen::Matrix4f M = X_BP.matrix().cast<float>();
    M.block<3, 3>(0, 0) = M.block<3, 3>(0, 0) * scale.cast<float>().asDiagonal();
    Instance in;
    std::copy(M.data(), M.data() + 16, in.model);
    in.albedo[0] = p.color.x();
    in.albedo[1] = p.color.y();
    in.albedo[2] = p.color.z();
    in.label = p.label;
    in.finish[0] = p.gloss;
    in.finish[1] = p.shininess;
    in.finish[2] = p.roughness;
    in.finish[3] = p.relief_size_m;
    mesh.instances.push_back(in);
  };
  for (const Primitive& p : scene.primitives) {
    switch (p.shape) {
      case Primitive::Shape::kBox:
        add(r.box, p.X_BP, p.size, p);
        break;
      case Primitive::Shape::kCylinder:
        add(r.cylinder, p.X_BP, p.size, p);
        break;
      case Primitive::Shape::kSphere:
        add(r.sphere, p.X_BP, p.size, p);
        break;
      case Primitive::Shape::kCapsuleX: {
        const double radius = p.size.y(), body = std::max(0.0, p.size.x() - 2 * radius);
        add(r.Capsule(radius > 0.0 ? body / (2 * radius) : 0.0), p.X_BP, Eigen::Vector3d::Constant(radius), p);
        break;
      }
      case Primitive::Shape::kEllipse:
        add(r.disc, p.X_BP, Eigen::Vector3d(p.size.x() / 2, p.size.y() / 2, 1.0), p);
        break;
      case Primitive::Shape::kRectangle:
        add(r.quad, p.X_BP, Eigen::Vector3d(p.size.x(), p.size.y(), 1.0), p);
        break;
    }
  }
  // in this order (ties in depth go to the later: the stains after the table)
  std::vector<Mesh*> meshes = {&r.box, &r.cylinder, &r.sphere};
  for (auto& [shape, m] : r.capsules) meshes.push_back(&m);
  meshes.push_back(&r.disc);
  meshes.push_back(&r.quad);
  for (Mesh* m : meshes) {
    if (m->instances.empty()) continue;
    glBindBuffer(GL_ARRAY_BUFFER, m->instance_vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m->instances.size() * sizeof(Instance)),
                 m->instances.data(), GL_STREAM_DRAW);
  }
  Eigen::Matrix4f light_vp = Eigen::Matrix4f::Identity();
  const std::array<Eigen::Vector4f, 4> flat_planes = ClipPlanes(scene.flat_clip);  // both passes'
  if (scene.light.shadows && shade) {  // (the labels do not depend on the light)
    light_vp = LightViewProjection(scene);
    r.ShadowPass(light_vp, flat_planes, meshes.data(), meshes.size());
  }
  const bool finishes = std::any_of(scene.primitives.begin(), scene.primitives.end(),
                                    [](const Primitive& p) { return p.gloss > 0.0f || p.roughness > 0.0f; });
  const bool shaded = finishes || scene.light.shadows;
  const Impl::Program& program = shaded ? r.lit : r.plain;
  if (shaded) r.EnsureShadowMap();  // (binds its framebuffer when it makes it: before Clear binds ours)
  r.Clear(scene.background);
  glUseProgram(program.id);
  const Eigen::Vector3f l = scene.light.direction_B.normalized();
  glUniform3f(program.light, l.x(), l.y(), l.z());
  glUniform1f(program.ambient, scene.light.ambient);
  glUniform1f(program.diffuse, scene.light.diffuse);
  const Eigen::Vector3f eye = camera.X_BC.translation().cast<float>();
  glUniform3f(program.eye, eye.x(), eye.y(), eye.z());
  glUniform1i(program.use_shadows, scene.light.shadows ? 1 : 0);
  glUniformMatrix4fv(program.light_vp, 1, GL_FALSE, light_vp.data());
  glUniform1i(program.shadow_map, 0);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, shaded ? r.shadow_texture : 0);
  const Eigen::Matrix4f VP = Projection(camera) * camera.X_BC.inverse().matrix().cast<float>();
  glUniformMatrix4fv(program.vp, 1, GL_FALSE, VP.data());
  EnableClip(true);
  // flat patches (stains) lie a fraction of a millimetre above the table: draw them after it,
  // in scene order, so that depth ties resolve to the later patch
  glDepthFunc(GL_LEQUAL);
  for (Mesh* m : meshes) {
    if (m->instances.empty()) continue;
    Cull(*m, r.cull_back_faces);
    SetClipPlanes(program.clip_planes, flat_planes, *m);
    glBindVertexArray(m->vao);
    glDrawElementsInstanced(GL_TRIANGLES, m->indices, GL_UNSIGNED_INT, nullptr, static_cast<GLsizei>(m->instances.size()));
  }
  EnableClip(false);
}

}  // namespace cleanarena::render
