"""The derivatives of the completed point: the chain-rule graph, the IFT and reduced Hessians."""

from __future__ import annotations

import hashlib

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..fast_eval import BufferedFunction
from ..kernels import _group_by_function, _kernel_derivatives, _selection, compiled_or_vm
from ..lower_level import ConvexLowerLevel
from ..symbols import casadi_name
from .forward import _Step
from .options import ImplicitOptions


def _csc(s: ca.Sparsity) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    return (np.array(s.row(), dtype=np.int64), np.array(s.colind(), dtype=np.int64),
            (s.size1(), s.size2()))



class _Derivatives:
    """`ImplicitSolver`'s derivative graph: the total derivatives of the completed point with
    respect to the free variables (chain rule, IFT on the lower levels' active sets) and the
    reduced Gauss-Newton and second-order Hessians."""

    # --- derivatives --------------------------------------------------------------------------
    def _build_derivatives(self, w: ca.SX, P: ca.SX, lbx: np.ndarray, ubx: np.ndarray) -> None:
        """The chain rule as a graph, built once. Nodes: the free variables u, then per step
        (declaration order) a definition's entries, or a lower level's parameters q followed
        by its outputs (y, lam, nu), then the reduced constraints c and the objective f. An
        edge j -> i carries d node_i / d node_j: a partial Jacobian entry of a definition, of
        q or of c (CasADi, structural nonzeros), of f (its gradient), or an entry of the IFT
        sensitivity dY/dq. Nodes are topologically ordered, so the total derivatives d node /
        du follow by one sweep over levels (nodes whose sources all lie in earlier levels),
        vectorised per level. Nodes that reach neither c, f nor the objective's curvature
        are dropped (e.g. multipliers nobody uses)."""
        prob = self.problem
        defs = [s for s in self.steps if s.kind == "define"]
        lls = [s for s in self.steps if s.kind == "lower_level"]
        # kernel outputs are differentiated per kernel (one Jacobian function mapped over its
        # argument columns, compiled to C with compile_kernels), the other definitions by
        # CasADi's flat Jacobian
        kernels = [prob.definitions[s.index].kernel for s in defs
                   if prob.definitions[s.index].kernel is not None]
        plain = [s for s in defs if prob.definitions[s.index].kernel is None]
        e_def = ca.vertcat(*[s.expression for s in plain]) if plain else ca.SX(0, 1)
        e_q = ca.vertcat(*[s.expression for s in lls]) if lls else ca.SX(0, 1)
        # the constraints of the reduced problem: every block that is not a definition, and
        # the bounds of defined variables as rows
        def_blocks = {d.block for d in prob.definitions}
        rows, lbc, ubc = [], [], []
        for b, (_, c, lo, hi) in enumerate(prob.constraint_blocks):
            if b not in def_blocks:
                rows.append(c)
                lbc.append(lo)
                ubc.append(hi)
        d_pos = np.concatenate([s.outputs for s in defs]) if defs else np.zeros(0, int)
        bounded = d_pos[np.isfinite(lbx[d_pos]) | np.isfinite(ubx[d_pos])]
        if bounded.size:
            rows.append(w[bounded.tolist()])
            lbc.append(lbx[bounded])
            ubc.append(ubx[bounded])
        c = ca.vertcat(*rows) if rows else ca.SX(0, 1)
        self.lbc = np.concatenate(lbc) if lbc else np.zeros(0)
        self.ubc = np.concatenate(ubc) if ubc else np.zeros(0)
        self.n_c = int(c.numel())
        self.eq = np.flatnonzero(self.lbc == self.ubc)
        self.ineq = np.flatnonzero(self.lbc != self.ubc)
        f = prob._objective
        H_f = ca.hessian(f, w)[0]
        J_f = ca.jacobian(f, w)
        mats = {"J_def": ca.jacobian(e_def, w), "J_q": ca.jacobian(e_q, w),
                "J_c": ca.jacobian(c, w), "J_f": J_f, "H_f": H_f}
        shapes = {k: _csc(M.sparsity()) for k, M in mats.items()}
        self._sym = {"w": w, "p": P, "f": f, "e_def": e_def, "e_q": e_q, "c": c}
        self._second: dict | None = None  # built by the first second-order call
        nz = [ca.sparsity_cast(M, ca.Sparsity.dense(M.nnz(), 1)) for M in mats.values()]
        self._derivs = BufferedFunction(ca.Function(
            casadi_name(prob.name, "implicit_derivatives"), [w, P],
            [f, ca.densify(c), ca.densify(e_q), *nz]))
        self._values = BufferedFunction(ca.Function(
            casadi_name(prob.name, "implicit_merit"), [w, P], [f, ca.densify(c)]))
        # the objective's curvature, on the entries of w it touches (Gauss-Newton needs it
        # positive semidefinite there)
        self._hess_vars = np.unique(np.array(H_f.sparsity().row(), dtype=int))
        r_h, ci_h, _ = shapes["H_f"]
        local = np.full(self.n_w, -1)
        local[self._hess_vars] = np.arange(self._hess_vars.size)
        self._hess_rc = (local[r_h], local[np.repeat(np.arange(self.n_w), np.diff(ci_h))])
        self._hess_const = (not bool(ca.depends_on(ca.vec(H_f), ca.vertcat(w, P)))
                            if H_f.nnz() else True)
        self._hess_ok: bool | None = None
        # --- nodes
        n_u = self.n_u
        node_of_w = np.full(self.n_w, -1)
        node_of_w[self.u_pos] = np.arange(n_u)
        n_nodes = n_u
        def_nodes = np.zeros(int(e_def.numel()), int)
        q_nodes = np.zeros(int(e_q.numel()), int)
        r_def = r_q = 0
        q_start = {}
        for s in self.steps:
            m = s.outputs.size
            if s.kind == "define":
                node_of_w[s.outputs] = np.arange(n_nodes, n_nodes + m)
                if prob.definitions[s.index].kernel is None:
                    def_nodes[r_def:r_def + m] = node_of_w[s.outputs]
                    r_def += m
                n_nodes += m
            else:
                n_p = int(s.expression.numel())
                q_start[id(s)] = r_q
                q_nodes[r_q:r_q + n_p] = np.arange(n_nodes, n_nodes + n_p)
                r_q += n_p
                n_nodes += n_p
                node_of_w[s.outputs] = np.arange(n_nodes, n_nodes + m)
                n_nodes += m
        c_nodes = np.arange(n_nodes, n_nodes + self.n_c)
        f_node = n_nodes + self.n_c
        n_nodes = f_node + 1
        # --- edges: (target, source, index into the value vector)
        tgt, src, val = [], [], []
        offset = 0

        def add_matrix(key, row_nodes):
            nonlocal offset
            r, ci, _ = shapes[key]
            col = np.repeat(np.arange(self.n_w), np.diff(ci))
            tgt.append(row_nodes[r])
            src.append(node_of_w[col])
            val.append(offset + np.arange(r.size))
            offset += r.size

        add_matrix("J_def", def_nodes)
        add_matrix("J_q", q_nodes)
        add_matrix("J_c", c_nodes)
        add_matrix("J_f", np.array([f_node]))
        # kernels: d z_k / d w = d fun / d a (a_k) * coef on the argument's variable
        self._kernel_groups = []
        for group in _group_by_function(kernels):
            fun = group[0].fun
            n_a, n_o = group[0].n_a, group[0].n_o
            outs = np.concatenate([kb.outputs for kb in group])
            args = ca.vec(ca.horzcat(*[kb.arguments for kb in group]))
            m = int(args.numel()) // n_a
            var, coef, const = _selection(args, w, P, group[0].name)
            tag = (f"implicit_{fun.name()}_"
                   f"{hashlib.sha256(fun.serialize().encode()).hexdigest()[:10]}")
            kd = _kernel_derivatives(fun, tag)
            jac, hess = kd.jac, kd.hess
            if self._compile:
                jac, hess = compiled_or_vm([jac, hess], tag, self._kernel_cache)
            k_e = np.arange(n_a * m)  # entry e of instance k at k n_a + e
            k_of = k_e // n_a
            pairs = np.flatnonzero(var >= 0)
            o = np.arange(n_o)
            # value index (k n_a + e) n_o + o of the mapped Jacobian's flat output
            vi = (pairs[:, None] * n_o + o[None, :]).ravel()
            tgt.append(node_of_w[outs[(k_of[pairs][:, None] * n_o + o[None, :]).ravel()]])
            src.append(np.repeat(node_of_w[var[pairs]], n_o))
            val.append(offset + vi)
            self._kernel_groups.append({
                "jac": BufferedFunction(jac.map(m)), "var": var, "coef": coef,
                "const": BufferedFunction(const), "scale": np.repeat(coef, n_o),
                "used": var >= 0, "hess": hess, "hess_sp": kd.hess.sparsity_out(0), "m": m,
                "n_a": n_a, "n_o": n_o, "outs": outs})
            offset += n_a * m * n_o
        # per lower-level group (all its instances, over all rounds): the IFT function
        self._sens = []
        by_ll: dict[int, list[_Step]] = {}
        for s in lls:
            by_ll.setdefault(id(prob.lower_levels[s.index].lower_level), []).append(s)
        for ss in by_ll.values():
            ll = prob.lower_levels[ss[0].index].lower_level
            grp = self._sensitivity_group(ll, ss, q_start)
            n, K, n_p = grp["n"], grp["K"], ll.n_p
            out_nodes = node_of_w[grp["out"]]  # (n, K)
            qn = q_nodes[grp["q"]]  # (n, n_p)
            tgt.append(np.broadcast_to(out_nodes[:, :, None], (n, K, n_p)).ravel())
            src.append(np.broadcast_to(qn[:, None, :], (n, K, n_p)).ravel())
            val.append(offset + np.arange(n * K * n_p))
            offset += n * K * n_p
            self._sens.append(grp)
        tgt, src, val = (np.concatenate(a) if a else np.zeros(0, int) for a in (tgt, src, val))
        # keep what reaches c, f or the curvature (backwards from those nodes)
        needed = np.zeros(n_nodes, bool)
        needed[c_nodes] = True
        needed[f_node] = True
        needed[node_of_w[self._hess_vars]] = True
        order = np.argsort(-tgt, kind="stable")  # targets from the last node down
        t_s, s_s = tgt[order], src[order]
        for i in range(t_s.size):  # nodes are topologically ordered: one backward pass
            if needed[t_s[i]]:
                needed[s_s[i]] = True
        keep = needed[tgt] & (src >= 0)
        tgt, src, val = tgt[keep], src[keep], val[keep]
        # levels (u: 0), and the edges sorted by (level, target)
        level = np.zeros(n_nodes, int)
        order = np.argsort(tgt, kind="stable")
        for i in order:
            level[tgt[i]] = max(level[tgt[i]], level[src[i]] + 1)
        # the final nodes (c, f) are read, never propagated into: handle them in the last
        # sweep with the direct u-terms, so that the sweep runs over the chain only
        final = tgt >= c_nodes[0] if self.n_c else tgt == f_node
        chain = ~final
        self._n_nodes, self._n_values = n_nodes, offset
        self._node_of_w, self._c_nodes, self._f_node = node_of_w, c_nodes, f_node
        key = np.lexsort((tgt[chain], level[tgt[chain]]))
        ct, cs, cv = tgt[chain][key], src[chain][key], val[chain][key]
        self._levels = []
        lv = level[ct]
        for L in np.unique(lv):
            sel = np.flatnonzero(lv == L)
            t_L = ct[sel]
            starts = np.flatnonzero(np.r_[True, t_L[1:] != t_L[:-1]])
            self._levels.append((cs[sel], cv[sel], t_L[starts], starts, t_L))
        # only the free variables that feed the chain get a column in the sweep (SICNav: the
        # controls, not the clearance slacks, which enter c and f directly)
        self._chain_u = np.unique(cs[cs < n_u]) if cs.size else np.zeros(0, int)
        col = np.full(n_u, -1)
        col[self._chain_u] = np.arange(self._chain_u.size)
        self._chain_col = col
        # the final rows: J~ = sum over sources of partial * d source / du; a source that is a
        # free variable contributes its partial directly
        ft, fs, fv = tgt[final], src[final], val[final]
        base = c_nodes[0] if self.n_c else f_node
        direct = fs < n_u
        self._final_direct = (ft[direct] - base, fs[direct], fv[direct])
        self._final_chain = (ft[~direct] - base, fs[~direct], fv[~direct])
        self._final_edges = (ft, fs, fv)
        self._def_nodes, self._q_nodes = def_nodes, q_nodes
        # rows of dw/du for the entries of w the objective curves
        hn = node_of_w[self._hess_vars]
        self._hess_u = (np.flatnonzero(hn < n_u), hn[hn < n_u])
        self._hess_chain = np.flatnonzero(hn >= n_u)
        self._hess_nodes = hn
        self._chain_nodes = int(np.count_nonzero(needed))

    def _sensitivity_group(self, ll: ConvexLowerLevel, ss: list[_Step], q_start: dict) -> dict:
        """The IFT data of the instances `ss` of `ll`: one mapped CasADi function for the KKT
        blocks at every instance, their positions in w and their rows of the stacked q."""
        y, q = ll.y, ll.p
        lam, nu = ca.SX.sym("lam", ll.n_g), ca.SX.sym("nu", ll.n_h)
        L = ll.f + (ca.dot(lam, ll.g) if ll.n_g else 0) + (ca.dot(nu, ll.h) if ll.n_h else 0)
        gy = ca.gradient(L, y)
        outs = [ca.jacobian(gy, y), ca.jacobian(ll.g, y), ca.jacobian(ll.h, y),
                ca.jacobian(gy, q), ca.jacobian(ll.g, q), ca.jacobian(ll.h, q)]
        fun = ca.Function(casadi_name(ll.name, "ift"), [y, q, lam, nu],
                          [ca.densify(o) for o in outs])
        n = len(ss)
        n_y, n_g = ll.n_y, ll.n_g
        out_pos = np.array([s.outputs for s in ss])  # (n, n_y + n_g + n_h)
        q_rows = np.array([q_start[id(s)] for s in ss])
        return {"ll": ll, "fun": BufferedFunction(fun.map(n)), "n": n, "out": out_pos,
                "y": out_pos[:, :n_y], "lam": out_pos[:, n_y:n_y + n_g],
                "nu": out_pos[:, n_y + n_g:], "q": q_rows[:, None] + np.arange(ll.n_p)[None, :],
                "K": int(out_pos.shape[1])}

    def _ift(self, grp: dict, w: np.ndarray, qvec: np.ndarray, opts: ImplicitOptions
             ) -> np.ndarray:
        """dY/dq per instance of a group, (n, K, n_p), by the IFT on the active sets."""
        ll, n = grp["ll"], grp["n"]
        n_y, n_g, n_h, n_p = ll.n_y, ll.n_g, ll.n_h, ll.n_p
        Y, Lam, Nu = w[grp["y"]], w[grp["lam"]], w[grp["nu"]]
        Q = qvec[grp["q"]]
        # the mapped function takes the instances as columns (CCS: column-major flat)
        H, Jg, Jh, Lq, gq, hq = grp["fun"](Y.ravel(), Q.ravel(), Lam.ravel(), Nu.ravel())
        H = H.reshape(n, n_y, n_y).transpose(0, 2, 1)
        Jg = Jg.reshape(n, n_y, n_g).transpose(0, 2, 1)
        Jh = Jh.reshape(n, n_y, n_h).transpose(0, 2, 1)
        Lq = Lq.reshape(n, n_p, n_y).transpose(0, 2, 1)
        gq = gq.reshape(n, n_p, n_g).transpose(0, 2, 1)
        hq = hq.reshape(n, n_p, n_h).transpose(0, 2, 1)
        scale = np.maximum(1.0, np.max(np.abs(Lam), axis=1, initial=0.0))
        act = (Lam > opts.active_tol * scale[:, None]).astype(float)  # (n, n_g)
        K = grp["K"]
        M = np.zeros((n, K, K))
        M[:, :n_y, :n_y] = H
        M[:, :n_y, n_y:n_y + n_g] = np.swapaxes(Jg, 1, 2) * act[:, None, :]
        M[:, :n_y, n_y + n_g:] = np.swapaxes(Jh, 1, 2)
        M[:, n_y:n_y + n_g, :n_y] = Jg * act[:, :, None]
        idx = np.arange(n_g)
        M[:, n_y + idx, n_y + idx] = 1.0 - act
        M[:, n_y + n_g:, :n_y] = Jh
        rhs = -np.concatenate([Lq, gq * act[:, :, None], hq], axis=1)
        try:
            return np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            # a degenerate active set (dependent rows): the least-squares solution per instance
            return np.stack([np.linalg.lstsq(M[i], rhs[i], rcond=None)[0] for i in range(n)])

    def derivatives(self, w: np.ndarray, p: np.ndarray, opts: ImplicitOptions,
                    lam: np.ndarray | None = None, *, hessian: bool = True) -> dict:
        """Objective, constraints and their reduced derivatives at a completed point w:
        ``grad`` (n_u), ``J`` (n_c, n_u), the Gauss-Newton Hessian ``H`` = W_h^T H_f W_h with
        W_h the total derivatives of the entries of w the objective curves (``Hw``: H_f
        there)."""
        f, c, qvec, jdef, jq, jc, jf, hf = self._derivs(w, p)
        parts = [jdef, jq, jc, jf]
        for kg in self._kernel_groups:
            a = kg["const"](p)[0] + np.where(kg["used"], kg["coef"] * w[np.maximum(kg["var"],
                                                                                   0)], 0.0)
            parts.append(kg["jac"](a)[0] * kg["scale"])
        for grp in self._sens:
            parts.append(self._ift(grp, w, qvec, opts).ravel())
        values = np.concatenate(parts)
        n_u, cu = self.n_u, self._chain_u
        Z = np.zeros((self._n_nodes, cu.size))
        Z[cu, np.arange(cu.size)] = 1.0
        for src, vi, targets, starts, _ in self._levels:
            Z[targets] = np.add.reduceat(values[vi, None] * Z[src], starts, axis=0)
        F = np.zeros((self.n_c + 1, n_u))
        r, sc, vi = self._final_direct
        np.add.at(F, (r, sc), values[vi])
        r, sc, vi = self._final_chain
        if r.size and cu.size:
            G = np.zeros((self.n_c + 1, cu.size))
            np.add.at(G, r, values[vi, None] * Z[sc])
            F[:, cu] += G
        hv = self._hess_vars
        Wh = np.zeros((hv.size, n_u))
        rows_u, u_of = self._hess_u
        Wh[rows_u, u_of] = 1.0
        if cu.size:
            Wh[np.ix_(self._hess_chain, cu)] = Z[self._hess_nodes[self._hess_chain]]
        Hs = np.zeros((hv.size, hv.size))
        Hs[self._hess_rc] = hf
        out = {"f": float(f[0]), "c": c.copy(), "grad": F[-1].copy(), "H": Wh.T @ Hs @ Wh,
               "Hw": Hs, "J": F[:-1].copy()}
        if opts.hessian == "second_order":
            lam = np.zeros(self.n_c) if lam is None else lam
            out["H_gn"] = out["H"]
            if hessian:
                out["H"] = self._second_order(w, p, values, Z, lam)
            else:  # computed when a QP needs it (not for the convergence test)
                out["H"] = None
                out["pending"] = (w.copy(), p, values, Z, lam.copy())
        return out

    def _second_order(self, w, p, values, Z, lam) -> np.ndarray:
        """W^T (sum_i abar_i hess phi_i) W, eigenvalues clipped at 0 (see `ImplicitOptions`)."""
        if self._second is None:
            self._build_second_order()
        so, n_u, cu = self._second, self.n_u, self._chain_u
        # adjoints: abar_i = d(F + lam^T c) / d node_i, one reverse sweep over the graph
        abar = np.zeros(self._n_nodes)
        if self.n_c:
            abar[self._c_nodes] = lam
        abar[self._f_node] = 1.0
        ft, fs, fv = self._final_edges
        np.add.at(abar, fs, values[fv] * abar[ft])
        for src, vi, _, _, t_edges in reversed(self._levels):
            np.add.at(abar, src, values[vi] * abar[t_edges])
        hnz = so["fun"](w, p, abar[self._def_nodes], abar[self._q_nodes],
                        lam if self.n_c else np.zeros(0))[0]
        rows, cols, vals = [so["rows"]], [so["cols"]], [hnz]
        for kg in self._kernel_groups:
            a = kg["const"](p)[0] + np.where(kg["used"], kg["coef"] * w[np.maximum(kg["var"],
                                                                                   0)], 0.0)
            lk = abar[self._node_of_w[kg["outs"]]]
            h = kg["hess_map"](a, lk)[0]
            r, c_, scale = kg["h_idx"]
            rows.append(r)
            cols.append(c_)
            vals.append(h[kg["h_take"]] * scale)
        r, c_, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        # dw/du on the rows the Hessian touches
        sup = so["support"]
        W = np.zeros((sup.size, n_u))
        nodes = self._node_of_w[sup]
        is_u = nodes < n_u
        W[np.flatnonzero(is_u), nodes[is_u]] = 1.0
        if cu.size:
            W[np.ix_(np.flatnonzero(~is_u), cu)] = Z[nodes[~is_u]]
        # sparse (the support is large at long horizons): duplicates are summed by scipy
        Hm = sp.csr_matrix((v, (so["local"][r], so["local"][c_])), shape=(sup.size, sup.size))
        Hr = W.T @ (Hm @ W)
        Hr = 0.5 * (Hr + Hr.T)
        ev, V = np.linalg.eigh(Hr)
        return (V * np.maximum(ev, 0.0)) @ V.T

    def _build_second_order(self) -> None:
        sym = self._sym
        w, P = sym["w"], sym["p"]
        a_def = ca.SX.sym("a_def", sym["e_def"].numel())
        a_q = ca.SX.sym("a_q", sym["e_q"].numel())
        a_c = ca.SX.sym("a_c", sym["c"].numel())
        ell = sym["f"]
        for a, e in ((a_def, sym["e_def"]), (a_q, sym["e_q"]), (a_c, sym["c"])):
            if e.numel():
                ell = ell + ca.dot(a, e)
        H = ca.hessian(ell, w)[0]
        r, ci, _ = _csc(H.sparsity())
        rows, cols = [r], [np.repeat(np.arange(self.n_w), np.diff(ci))]
        fun = ca.Function(casadi_name(self.problem.name, "implicit_hessian"),
                          [w, P, a_def, a_q, a_c],
                          [ca.sparsity_cast(H, ca.Sparsity.dense(H.nnz(), 1))])
        for kg in self._kernel_groups:
            m, n_a = kg["m"], kg["n_a"]
            sp_ = kg["hess_sp"]
            hr, hci = np.array(sp_.row()), np.array(sp_.colind())
            hc = np.repeat(np.arange(n_a), np.diff(hci))
            nnz = hr.size
            # instance k's triu entry (hr, hc) at k nnz + j of the mapped output; both
            # arguments must be variables; off-diagonal entries count twice (symmetric)
            k = np.repeat(np.arange(m), nnz)
            e1, e2 = np.tile(hr, m) + k * n_a, np.tile(hc, m) + k * n_a
            ok = (kg["var"][e1] >= 0) & (kg["var"][e2] >= 0)
            take = np.flatnonzero(ok)
            v1, v2 = kg["var"][e1[take]], kg["var"][e2[take]]
            sc = kg["coef"][e1[take]] * kg["coef"][e2[take]]
            off = e1[take] != e2[take]
            kg["h_take"] = np.concatenate([take, take[off]])
            kg["h_idx"] = (np.concatenate([v1, v2[off]]), np.concatenate([v2, v1[off]]),
                           np.concatenate([sc, sc[off]]))
            kg["hess_map"] = BufferedFunction(kg["hess"].map(m))
            rows.append(kg["h_idx"][0])
            cols.append(kg["h_idx"][1])
        support = np.unique(np.concatenate(rows + cols))
        local = np.full(self.n_w, -1)
        local[support] = np.arange(support.size)
        self._second = {"fun": BufferedFunction(fun), "rows": rows[0], "cols": cols[0],
                        "support": support, "local": local}

