"""noslip's Gauss-Seidel sweep with a block of threads per world (`physics.noslip_sweep = "block"`).

mujoco_warp 4.0.0 runs the sweep (`_noslip_solve`) with one thread per world: that thread walks its world's
friction rows one after the other, and for each row reads the row's Jacobian against qacc and adds the row's
column of M^-1 J' back into qacc, a loop over the dofs each time. On a card that is a chain of dependent
memory reads, and the step waits for the world with the most contacts: 56 % of the device time of a grasping
step at 8,192 worlds (BENCHMARKS.md). Here the same sweep, row by row in the same order with the same scalar
updates (mujoco_warp's own QCQP solvers), runs on a block per world: the block's threads share each row's dot
products and qacc update, and qacc stays in shared memory for the whole sweep. Only the order of the sums in
a dot product differs, so the forces agree to rounding.

Covered: dof and tendon friction loss rows and elliptic contacts (grit's cone), dense or sparse Jacobians,
without sleeping. Anything else (pyramidal cones, sleeping) keeps mujoco_warp's kernel: `supports` says which.
"""

# ruff: noqa: UP018  (int(0), float(0.0): warp kernel variables that loops mutate, as mujoco_warp writes them)

from __future__ import annotations

import functools


def supports(m) -> bool:
    """Whether this kernel can take the sweep of the mujoco_warp model `m`."""
    from mujoco_warp._src import types

    sleep = bool(m.opt.enableflags & types.EnableBit.SLEEP)
    return m.opt.cone == types.ConeType.ELLIPTIC and not sleep and m.nv > 0


@functools.cache
def sweep_kernel(nv: int, is_sparse: bool):
    """The block-per-world sweep for models of `nv` dofs; same parameters as mujoco_warp's `_noslip_solve`."""
    from grit_cli.sim import warp_runtime

    wp = warp_runtime.init()
    from mujoco_warp._src import math, types
    from mujoco_warp._src.solver import _qcqp, _qcqp2, _qcqp3

    NV = nv
    IS_SPARSE = is_sparse
    FRICTION_DOF = int(types.ConstraintType.FRICTION_DOF)
    FRICTION_TENDON = int(types.ConstraintType.FRICTION_TENDON)
    CONTACT_ELLIPTIC = int(types.ConstraintType.CONTACT_ELLIPTIC)
    MINVAL = types.MJ_MINVAL

    @wp.func
    def row_dot(
        efc_J_rownnz_in: wp.array2d[int],
        efc_J_rowadr_in: wp.array2d[int],
        efc_J_colind_in: wp.array3d[int],
        efc_J_in: wp.array3d[float],
        worldid: int,
        row: int,
        lane: int,
        nthreads: int,
        qacc: wp.tile(dtype=float, shape=(NV,), storage="shared"),
    ) -> float:
        """This thread's share of J[row] . qacc (the block's shares sum to it)."""
        part = float(0.0)
        if wp.static(IS_SPARSE):
            rowadr = efc_J_rowadr_in[worldid, row]
            for k in range(lane, efc_J_rownnz_in[worldid, row], nthreads):
                part += efc_J_in[worldid, 0, rowadr + k] * qacc[efc_J_colind_in[worldid, 0, rowadr + k]]
        else:
            for k in range(lane, wp.static(NV), nthreads):
                part += efc_J_in[worldid, row, k] * qacc[k]
        return part

    @wp.kernel(module="unique", enable_backward=False)
    def kernel(
        # Model:
        nv: int,
        opt_noslip_tolerance: wp.array[float],
        opt_noslip_iterations: int,
        # Data in:
        nefc_in: wp.array[int],
        contact_friction_in: wp.array[types.vec5],
        contact_dim_in: wp.array[int],
        efc_type_in: wp.array2d[int],
        efc_id_in: wp.array2d[int],
        efc_J_rownnz_in: wp.array2d[int],
        efc_J_rowadr_in: wp.array2d[int],
        efc_J_colind_in: wp.array3d[int],
        efc_J_in: wp.array3d[float],
        efc_D_in: wp.array2d[float],
        efc_aref_in: wp.array2d[float],
        efc_frictionloss_in: wp.array2d[float],
        njmax_in: int,
        # In:
        noslip_Y_in: wp.array3d[float],
        noslip_A_in: wp.array2d[types.vec5],
        inertia_scale_in: wp.array[float],
        # Data out:
        solver_niter_out: wp.array[int],
        qacc_out: wp.array2d[float],
        efc_force_out: wp.array2d[float],
    ):
        worldid, lane = wp.tid()
        nthreads = wp.block_dim()
        nefc = wp.min(nefc_in[worldid], njmax_in)
        if nefc == 0:
            return

        qacc = wp.tile_load(qacc_out[worldid], shape=wp.static(NV), storage="shared")
        scale = inertia_scale_in[worldid]
        tolerance = opt_noslip_tolerance[worldid % opt_noslip_tolerance.shape[0]]

        niter = int(0)
        while niter < opt_noslip_iterations:
            improvement = float(0.0)

            # correct for cost change at iter 0
            if niter == 0:
                part = float(0.0)
                for efcid in range(lane, nefc, nthreads):
                    efc_D = efc_D_in[worldid, efcid]
                    if efc_D > 0.0:
                        f0 = efc_force_out[worldid, efcid]
                        part += 0.5 * f0 * f0 / efc_D
                improvement = wp.tile_extract(wp.tile_sum(wp.tile(part)), 0)

            # dry friction: the block finds friction rows nthreads rows at a time, then takes them in order
            base = int(0)
            while base < nefc:
                flag = int(0)
                if base + lane < nefc:
                    t = efc_type_in[worldid, base + lane]
                    if t == FRICTION_DOF or t == FRICTION_TENDON:
                        flag = 1
                if wp.tile_extract(wp.tile_sum(wp.tile(flag)), 0) > 0:
                    for efcid in range(base, wp.min(base + nthreads, nefc)):
                        efc_type = efc_type_in[worldid, efcid]
                        if efc_type != FRICTION_DOF and efc_type != FRICTION_TENDON:
                            continue
                        part = row_dot(efc_J_rownnz_in, efc_J_rowadr_in, efc_J_colind_in, efc_J_in, worldid,
                                       efcid, lane, nthreads, qacc)  # fmt: skip
                        r = wp.tile_extract(wp.tile_sum(wp.tile(part)), 0) - efc_aref_in[worldid, efcid]
                        Adiag = wp.max(MINVAL, noslip_A_in[worldid, efcid][0])
                        f_old = efc_force_out[worldid, efcid]
                        frictionloss = efc_frictionloss_in[worldid, efcid]
                        f = wp.clamp(f_old - r / Adiag, -frictionloss, frictionloss)
                        df = f - f_old
                        improvement -= 0.5 * df * df * Adiag + df * r
                        if df != 0.0:
                            Y = wp.tile_load(noslip_Y_in[worldid, efcid], shape=wp.static(NV))
                            wp.tile_axpy(df, Y, qacc)
                            if lane == 0:  # after the update's sync: every thread has read the old force
                                efc_force_out[worldid, efcid] = f
                base += nthreads

            # contact friction (elliptic cones): mujoco_warp's _noslip_elliptic, its dots and update shared
            rowid = int(0)
            while rowid < nefc:
                if efc_type_in[worldid, rowid] != CONTACT_ELLIPTIC:
                    rowid += 1
                    continue
                conid = efc_id_in[worldid, rowid]
                dim = contact_dim_in[conid]
                if rowid + dim > nefc:
                    break
                n = dim - 1

                # A submatrix (upper triangle is precomputed)
                Ac = types.mat55()
                for k in range(n):
                    Ak = noslip_A_in[worldid, rowid + 1 + k]
                    for l in range(k, n):
                        Ac[k, l] = Ak[l]
                        Ac[l, k] = Ak[l]

                # residual (one reduction for the n rows), old force, clamp diagonal
                parts = types.vec5(0.0)
                for k in range(n):
                    parts[k] = row_dot(efc_J_rownnz_in, efc_J_rowadr_in, efc_J_colind_in, efc_J_in, worldid,
                                       rowid + 1 + k, lane, nthreads, qacc)  # fmt: skip
                sums = wp.tile_extract(wp.tile_sum(wp.tile(parts, preserve_type=True)), 0)
                res = types.vec5(0.0)
                oldforce = types.vec5(0.0)
                for k in range(n):
                    res[k] = sums[k] - efc_aref_in[worldid, rowid + 1 + k]
                    oldforce[k] = efc_force_out[worldid, rowid + 1 + k]
                    Ac[k, k] = wp.max(1.0e-10, Ac[k, k])

                # b subvector + A_rest f_rest
                bc = types.vec5(0.0)
                for k in range(n):
                    val = res[k]
                    for l in range(n):
                        val -= Ac[k, l] * oldforce[l]
                    bc[k] = val

                # guard for normal force == 0, otherwise QCQP
                friction = contact_friction_in[conid]
                normal = efc_force_out[worldid, rowid]
                force = types.vec5(0.0)
                if normal >= MINVAL:
                    active = bool(False)
                    if n == 2:
                        force, active = _qcqp2(Ac, bc, friction, normal)
                    elif n == 3:
                        force, active = _qcqp3(Ac, bc, friction, normal)
                    else:
                        force, active = _qcqp(Ac, bc, friction, normal, n)
                    # on constraint: put force on ellipsoid, in case QCQP is approximate
                    if active:
                        s = float(0.0)
                        for k in range(n):
                            fk = math.safe_div(force[k], friction[k])
                            s += fk * fk
                        scl = wp.sqrt(normal * normal / wp.max(MINVAL, s))
                        for k in range(n):
                            force[k] = force[k] * scl

                # cost change; keep the old force if it would rise
                delta = types.vec5(0.0)
                for k in range(n):
                    delta[k] = force[k] - oldforce[k]
                change = float(0.0)
                for k in range(n):
                    Adelta = float(0.0)
                    for l in range(n):
                        Adelta += Ac[k, l] * delta[l]
                    change += 0.5 * delta[k] * Adelta + delta[k] * res[k]
                if change <= 1.0e-10:
                    dqacc = wp.tile_zeros(shape=wp.static(NV), dtype=float)
                    for k in range(n):
                        Y = wp.tile_load(noslip_Y_in[worldid, rowid + 1 + k], shape=wp.static(NV))
                        wp.tile_axpy(delta[k], Y, dqacc)
                    wp.tile_axpy(1.0, dqacc, qacc)
                    if lane == 0:  # after the update's syncs: every thread has read the old forces
                        for k in range(n):
                            efc_force_out[worldid, rowid + 1 + k] = force[k]
                    improvement -= change
                rowid += dim

            improvement *= scale
            niter += 1
            if improvement < tolerance:
                break

        wp.tile_store(qacc_out[worldid], qacc)
        if lane == 0:
            solver_niter_out[worldid] += niter

    return kernel
