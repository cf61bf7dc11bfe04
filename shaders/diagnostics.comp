// The GL backends' device diagnostics (gl_common's GlDiagnostics): core/diagnostics.hpp's terms
// and cuda/diagnostics.hpp's reduction, in double, over the float state in shader storage
// buffers. Every intermediate is `precise` (no contraction), so each node's terms round as the
// host's do; the sums' order is the CUDA reduction's: invocation t of group g adds the nodes
// g * 256 + t + k * (groups * 256) in turn, the group halves its partials in shared memory, and
// one group (FINAL_PASS) halves the groups' partials.

layout(local_size_x = 256) in;

struct Partial {
  double kinetic;
  double potential;
  double max_displacement;
  int unbounded_node;  // lowest index, or -1
  int pad;
};

layout(std430, binding = 0) restrict buffer Params {
  double ks[3];
  double rest[12];
  double gravity[3];
  double inv_h;
  double centre[3];
  double distance;
  int n;
  int verlet;  // velocities hold x_prev
  int groups;  // of the first pass
};
layout(std430, binding = 1) restrict buffer Partials { Partial partials[]; };
#ifndef FINAL_PASS
layout(std430, binding = 2) restrict readonly buffer Position { vec4 position[]; };
layout(std430, binding = 3) restrict readonly buffer Velocity { vec4 velocity[]; };
layout(std430, binding = 4) restrict buffer Before { vec4 before[]; };
#endif

shared double s_kinetic[256];
shared double s_potential[256];
shared double s_max[256];
shared int s_unbounded[256];

Partial combine(Partial a, Partial b) {
  precise double k = a.kinetic + b.kinetic;
  precise double p = a.potential + b.potential;
  a.kinetic = k;
  a.potential = p;
  if (b.max_displacement > a.max_displacement) a.max_displacement = b.max_displacement;
  if (b.unbounded_node >= 0 && (a.unbounded_node < 0 || b.unbounded_node < a.unbounded_node))
    a.unbounded_node = b.unbounded_node;
  return a;
}

Partial empty_partial() { return Partial(0.0lf, 0.0lf, 0.0lf, -1, 0); }

double dot3(dvec3 a, dvec3 b) {
  precise double r = a.x * b.x + a.y * b.y + a.z * b.z;
  return r;
}

#ifndef FINAL_PASS
const ivec2 kForward[6] = ivec2[](ivec2(1, 0), ivec2(0, 1), ivec2(1, 1), ivec2(1, -1), ivec2(2, 0), ivec2(0, 2));
const int kForwardDirection[6] = int[](0, 2, 4, 6, 8, 10);

bool is_finite(double a) {
  precise double z = a - a;
  return z == 0.0lf;
}

Partial node_partial(int i) {
  int ix = i % n, iy = i / n;
  dvec3 x = dvec3(position[i].xyz);
  double w = double(position[i].w);
  dvec3 q = dvec3(velocity[i].xyz);
  precise dvec3 dv = x - q;
  precise dvec3 v_verlet = dv * inv_h;
  dvec3 v = verlet != 0 ? v_verlet : q;
  Partial r = empty_partial();
  if (w >= 0.0lf) {
    precise double ke = 0.5lf * w * dot3(v, v);
    precise double g = -(w * (gravity[0] * x.x + gravity[1] * x.y + gravity[2] * x.z));
    r.kinetic = ke;
    r.potential = g;
  }
  for (int s = 0; s < 6; ++s) {
    ivec2 j = ivec2(ix, iy) + kForward[s];
    if (j.x < 0 || j.y < 0 || j.x >= n || j.y >= n) continue;
    precise dvec3 d = x - dvec3(position[j.y * n + j.x].xyz);
    precise double stretch = sqrt(dot3(d, d)) - rest[kForwardDirection[s]];
    int kind = kForwardDirection[s] < 4 ? 0 : (kForwardDirection[s] < 8 ? 1 : 2);
    precise double e = 0.5lf * ks[kind] * stretch * stretch;
    precise double sum = r.potential + e;
    r.potential = sum;
  }
  precise dvec3 moved = x - dvec3(before[i].xyz);
  r.max_displacement = sqrt(dot3(moved, moved));
  precise dvec3 from_centre = x - dvec3(centre[0], centre[1], centre[2]);
  bool finite = is_finite(x.x) && is_finite(x.y) && is_finite(x.z) && is_finite(v.x) && is_finite(v.y) &&
                is_finite(v.z);
  if (!(finite && dot3(from_centre, from_centre) <= distance * distance)) r.unbounded_node = i;
  return r;
}
#endif

void main() {
  int t = int(gl_LocalInvocationID.x);
  Partial acc = empty_partial();
#ifndef FINAL_PASS
  int nodes = n * n;
  int stride = groups * 256;
  for (int i = int(gl_WorkGroupID.x) * 256 + t; i < nodes; i += stride) {
    acc = combine(acc, node_partial(i));
    before[i] = position[i];
  }
#else
  // A copy first: a member of a restrict buffer cannot be passed as an unqualified parameter
  // (NVIDIA's compiler refuses it; Mesa's accepts it).
  for (int g = t; g < groups; g += 256) {
    Partial p = partials[g];
    acc = combine(acc, p);
  }
#endif
  s_kinetic[t] = acc.kinetic;
  s_potential[t] = acc.potential;
  s_max[t] = acc.max_displacement;
  s_unbounded[t] = acc.unbounded_node;
  barrier();
  for (int width = 128; width > 0; width /= 2) {
    if (t < width) {
      Partial a = Partial(s_kinetic[t], s_potential[t], s_max[t], s_unbounded[t], 0);
      Partial b = Partial(s_kinetic[t + width], s_potential[t + width], s_max[t + width], s_unbounded[t + width], 0);
      a = combine(a, b);
      s_kinetic[t] = a.kinetic;
      s_potential[t] = a.potential;
      s_max[t] = a.max_displacement;
      s_unbounded[t] = a.unbounded_node;
    }
    barrier();
  }
  if (t == 0) {
    Partial r = Partial(s_kinetic[0], s_potential[0], s_max[0], s_unbounded[0], 0);
#ifndef FINAL_PASS
    partials[gl_WorkGroupID.x] = r;
#else
    partials[groups] = r;  // the result, after the groups' partials
#endif
  }
}
