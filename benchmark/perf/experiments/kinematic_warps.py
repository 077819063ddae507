"""GPU experiment behind results/perf/2026-12-13-h100-kinematic-launch-order.log: where the kinematic bounds
kernel loses its time on a GPU. Same states, same kernels: (W, J) against (J, W) launches, rest states, and
states sorted so that each warp's threads take the same path (what compacting the slow searches would give).

Compile first on any machine:  python benchmark/perf/experiments/kinematic_warps.py --precompile
(CUDA code into .gpu/cache), then on the GPU, with .gpu/cache copied to /tmp/wcache:
python benchmark/perf/experiments/kinematic_warps.py
"""
import sys
import time
import numpy as np
import warp as wp
wp.config.quiet = True
if "--precompile" in sys.argv:
    wp.config.kernel_cache_dir = ".gpu/cache"
    from benchmark.perf.cuda_cache import compile_on_every_cpu_load
    compile_on_every_cpu_load(90)
    device = "cpu"; W = 4096
else:
    wp.config.kernel_cache_dir = "/tmp/wcache"; wp.config.cuda_output = "cubin"
    device = "cuda"; W = 1 << 20
import robots
from benchmark.perf.kinematic import trajectory_states
from shields.kinematic import KinematicShield
from shields.kinematic.kernels import kernels_for

K = kernels_for(wp.float32)

@wp.kernel
def jmajor_kernel(qpos: wp.array2d(dtype=wp.float32), qvel: wp.array2d(dtype=wp.float32),
                  qacc: wp.array2d(dtype=wp.float32), joints: wp.array(dtype=K.Joint),
                  lo_out: wp.array2d(dtype=wp.float32), hi_out: wp.array2d(dtype=wp.float32)):
    j, w = wp.tid()
    lo, hi, safe = K.acceleration_bounds(qpos[j, w], qvel[j, w], qacc[j, w], joints[j])
    lo_out[j, w] = lo
    hi_out[j, w] = hi

@wp.kernel
def wmajor_kernel(qpos: wp.array2d(dtype=wp.float32), qvel: wp.array2d(dtype=wp.float32),
                  qacc: wp.array2d(dtype=wp.float32), joints: wp.array(dtype=K.Joint),
                  lo_out: wp.array2d(dtype=wp.float32), hi_out: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    lo, hi, safe = K.acceleration_bounds(qpos[w, j], qvel[w, j], qacc[w, j], joints[j])
    lo_out[w, j] = lo
    hi_out[w, j] = hi

dt = 0.1
lim = robots.joint_limits("iiwa7").for_time_step(dt)
base = trajectory_states(lim, dt, 16384)
sh = KinematicShield(lim, dt, device=device, dtype=np.float32)
reps = -(-W // 16384)
p, v, a = (np.tile(x, (reps, 1))[:W].astype(np.float32) for x in base)
J = p.shape[1]

def timeit(fn):
    fn(); wp.synchronize()
    n, s = 0, time.perf_counter()
    while True:
        fn(); n += 1; wp.synchronize()
        e = time.perf_counter() - s
        if e > 0.5 and n >= 3:
            return W * J / (e / n)

arrs = [wp.array(x, device=device) for x in (p, v, a)]
lo_w, hi_w = wp.empty((W, J), device=device), wp.empty((W, J), device=device)
print(f"A0 old (W,J) launch, trajectory states: {timeit(lambda: wp.launch(wmajor_kernel, dim=(W, J), inputs=[*arrs, sh.joints], outputs=[lo_w, hi_w], device=device)):.3e} joint-bounds/s", flush=True)
print(f"A shield.bounds (joint-major launch), trajectory states: {timeit(lambda: sh.bounds(*arrs)):.3e} joint-bounds/s", flush=True)
lo, hi = (x.numpy() for x in sh.bounds(*arrs))
L = sh.limits
cap_hi = np.minimum(a + L.jerk_max * dt, L.acceleration_max); cap_lo = np.maximum(a + L.jerk_min * dt, L.acceleration_min)
span = L.acceleration_max - L.acceleration_min
slow = (np.abs(hi - cap_hi) > 1e-5 * span).astype(int) + (np.abs(lo - cap_lo) > 1e-5 * span).astype(int)
print("share of sides past the cap:", slow.mean() / 2, flush=True)
z = np.zeros_like(p)
rest = [wp.array(x, device=device) for x in (z, z, z)]
print(f"C (W,J) rest states: {timeit(lambda: sh.bounds(*rest)):.3e}", flush=True)
T = [wp.array(np.ascontiguousarray(x.T), device=device) for x in (p, v, a)]
lo_t, hi_t = wp.empty((J, W), device=device), wp.empty((J, W), device=device)
run = lambda arrs3: wp.launch(jmajor_kernel, dim=(J, W), inputs=[*arrs3, sh.joints], outputs=[lo_t, hi_t], device=device)
print(f"B (J,W) trajectory states: {timeit(lambda: run(T)):.3e}", flush=True)
order = np.argsort(slow.T, axis=1, kind="stable")
S = [wp.array(np.take_along_axis(np.ascontiguousarray(x.T), order, axis=1), device=device) for x in (p, v, a)]
print(f"D (J,W) sorted by slow sides: {timeit(lambda: run(S)):.3e}", flush=True)
