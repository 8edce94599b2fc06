"""Declared stages: the stage map survives every reduction, shifts as declared, and bad
declarations are refused with errors that name the culprit."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bilevel as bl

PAIR_KINDS = ("standard", "standard_box", "upper_only", "h_free", "box", "box_lower_only",
              "box_fixed", "box_free")


@st.composite
def staged_mpcc(draw):
    """A random MPCC with T stages of n_s variables each (placed at random positions of w, in
    the same order within every stage) and some global variables. Every staged row or pair uses
    at least one variable of its own stage (plus maybe globals), every global one only globals,
    so which stage an entry derived from it belongs to can be read off its dependencies."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))  # uniform draws: more variety
    T, n_s, n_glob = int(rng.integers(1, 4)), int(rng.integers(1, 3)), int(rng.integers(0, 3))
    labels = rng.permutation(np.repeat(np.arange(-1, T), [n_glob] + [n_s] * T))
    count = {t: 0 for t in range(-1, T)}
    symbols, by_stage = [], {t: [] for t in range(-1, T)}
    for t in labels:
        name = f"glob_{count[t]}" if t < 0 else f"v{t}_{count[t]}"
        count[int(t)] += 1
        sym = ca.SX.sym(name)
        symbols.append(sym)
        by_stage[int(t)].append(sym)
    w = ca.vertcat(*symbols)
    stages_allowed = list(range(T)) + ([-1] if n_glob else [])

    def side(t, single):
        own = by_stage[t]
        if single:
            return float(rng.choice([-2.0, 1.0, 3.0])) * own[rng.integers(len(own))] \
                + rng.normal()
        used = [own[rng.integers(len(own))]]
        if t >= 0 and n_glob and rng.random() < 0.5:
            used.append(by_stage[-1][rng.integers(n_glob)])
        e = rng.normal() + sum(rng.normal() * v for v in used)
        return e + rng.normal() * used[0] ** 2

    G, H, lbG, lbH, ubH, pair_stage = [], [], [], [], [], []
    for _ in range(draw(st.integers(1, 5))):
        t = int(rng.choice(stages_allowed))
        kind = str(rng.choice(PAIR_KINDS + ("box",) * 3))  # box pairs lift variables
        l = rng.normal()
        u = l + 1.0
        lg, lo, hi = {"standard": (0.0, l, np.inf), "standard_box": (0.0, l, u),
                      "upper_only": (0.0, -np.inf, u), "h_free": (0.0, -np.inf, np.inf),
                      "box": (-np.inf, l, u), "box_lower_only": (-np.inf, l, np.inf),
                      "box_fixed": (-np.inf, l, l), "box_free": (-np.inf, -np.inf, np.inf)}[kind]
        G.append(side(t, rng.random() < 0.5))
        H.append(side(t, rng.random() < 0.5))
        lbG.append(lg)
        lbH.append(lo)
        ubH.append(hi)
        pair_stage.append(t)
    rows, row_stage = [], []
    for _ in range(draw(st.integers(0, 3))):
        t = int(rng.choice(stages_allowed))
        rows.append(side(t, False))
        row_stage.append(t)
    stages = bl.StageMap(labels, row_stage, pair_stage)
    m = bl.MPCC(w=w, f=ca.sumsqr(w), G=ca.vertcat(*G), H=ca.vertcat(*H),
                g=ca.vertcat(*rows) if rows else None, lbg=-np.ones(len(rows)),
                ubg=np.ones(len(rows)), lbG=lbG, lbH=lbH, ubH=ubH, name="staged",
                stages=stages)
    return m, by_stage, T


def _expected(expr: ca.SX, x: ca.SX, n_old: int, old_stage: np.ndarray,
              new_stage: dict[int, int]) -> int | None:
    """The stage an entry of a reduced problem must have, from what it depends on: the unique
    stage of the staged source variables it uses, -1 if it uses only global ones; if it uses
    no source variable, the stage of the appended variables it uses (None: not known yet)."""
    cols = np.array(ca.jacobian_sparsity(expr, x).get_col(), dtype=int)
    old = cols[cols < n_old]
    if old.size:
        staged = {int(s) for s in old_stage[old] if s >= 0}
        assert len(staged) <= 1, f"{expr} mixes stages {staged}"
        return staged.pop() if staged else -1
    known = {new_stage[c] for c in cols if c in new_stage}
    assert len(known) <= 1
    return known.pop() if known else None


def _check_step(source_map: bl.StageMap, n_old: int, x: ca.SX, g: ca.SX, n_g_old: int,
                target_map: bl.StageMap, extras_global: bool) -> None:
    """One reduction: the source's map is a prefix of the target's, and every appended
    variable and row has the stage its dependencies say (strategy extras: global)."""
    np.testing.assert_array_equal(target_map.variables[:n_old], source_map.variables)
    np.testing.assert_array_equal(target_map.rows[:n_g_old], source_map.rows)
    n_x = int(x.numel())
    new_rows = list(range(n_g_old, int(g.numel())))
    if extras_global:
        np.testing.assert_array_equal(target_map.variables[n_old:], -1)
        new_stage = {c: -1 for c in range(n_old, n_x)}
    else:  # an appended variable takes the stage of the appended rows defining it
        new_stage = {}
        for r in new_rows:
            e = _expected(g[r], x, n_old, source_map.variables, {})
            cols = np.array(ca.jacobian_sparsity(g[r], x).get_col(), dtype=int)
            for c in cols[cols >= n_old]:
                assert new_stage.setdefault(int(c), e) == e
        assert sorted(new_stage) == list(range(n_old, n_x)), "an appended variable is unused"
        np.testing.assert_array_equal(
            target_map.variables[n_old:], [new_stage[c] for c in range(n_old, n_x)])
    for r in new_rows:
        assert target_map.rows[r] == _expected(g[r], x, n_old, source_map.variables, new_stage)


@settings(max_examples=60, deadline=None)
@given(staged_mpcc(), st.sampled_from(sorted(bl.LOCAL_STRATEGIES)))
def test_the_stage_map_survives_every_reduction(data, strategy):
    m, _, _ = data
    cm, _ = bl.Canonicalize().apply(m)
    assert cm.stages.variables.size == int(cm.z.numel())
    assert cm.stages.rows.size == int(cm.g.numel()) and cm.stages.pairs.size == cm.n_comp
    _check_step(m.stages, m.n_w, cm.z, cm.g, m.n_g, cm.stages, extras_global=False)
    deps = {}
    for j in range(cm.n_comp):  # a canonical pair: the stage of what its sides use
        deps[j] = _expected(ca.vertcat(cm.G[j], cm.H[j]), cm.z, m.n_w, m.stages.variables,
                            {c: int(cm.stages.variables[c]) for c in range(m.n_w,
                                                                          int(cm.z.numel()))})
    np.testing.assert_array_equal(cm.stages.pairs, [deps[j] for j in range(cm.n_comp)])
    for slacks in (False, True):
        c2 = cm
        if slacks:
            c2, _ = bl.SideSlacks().apply(cm)
            _check_step(cm.stages, int(cm.z.numel()), c2.z, c2.g, int(cm.g.numel()),
                        c2.stages, extras_global=False)
            np.testing.assert_array_equal(c2.stages.pairs, cm.stages.pairs)
        nlp, _ = bl.make_strategy(strategy).apply(c2)
        assert nlp.stages.variables.size == int(nlp.x.numel())
        assert nlp.stages.rows.size == int(nlp.g.numel())
        _check_step(c2.stages, int(c2.z.numel()), nlp.x, nlp.g, int(c2.g.numel()),
                    nlp.stages, extras_global=True)
        np.testing.assert_array_equal(nlp.stages.pairs, c2.stages.pairs)


@settings(max_examples=60, deadline=None)
@given(staged_mpcc(), st.integers(0, 2**31))
def test_the_shifted_point_is_what_the_declared_stages_say(data, seed):
    m, by_stage, T = data
    w = np.random.default_rng(seed).normal(size=m.n_w)
    shifted = m.stages.shift(w)
    for t in range(T):
        source = min(t + 1, T - 1)  # the last stage is repeated
        for k, sym in enumerate(by_stage[t]):
            got = shifted[m.index_of(sym)]
            np.testing.assert_array_equal(got, w[m.index_of(by_stage[source][k])])
    for sym in by_stage[-1]:
        np.testing.assert_array_equal(shifted[m.index_of(sym)], w[m.index_of(sym)])

    def fill(v):
        for k, sym in enumerate(by_stage[T - 1]):
            v[m.index_of(sym)] = 100.0 + k

    filled = m.stages.shift(w, fill=fill)
    for k, sym in enumerate(by_stage[T - 1]):
        assert filled[m.index_of(sym)] == 100.0 + k
    if T > 1:
        keep = np.ones(m.n_w, bool)
        keep[m.stages.indices(T - 1)] = False
        np.testing.assert_array_equal(filled[keep], shifted[keep])


# --- a staged bilevel MPC: declaration, solver, multipliers -------------------------------------
T = 4


def _follower() -> bl.ConvexLowerLevel:
    a, q = ca.SX.sym("a"), ca.SX.sym("q", 2)
    return bl.ConvexLowerLevel(variables=a, parameters=q, objective=(a - q[0]) ** 2,
                               inequalities=[a - q[1], -a - 1], inequality_names=["cap", "floor"],
                               name="follower")


def _staged_problem():
    """x_{t+1} = x_t + 0.5 u_t with x_0 a parameter; stage t holds u_t, x_{t+1} and a follower
    that tracks x_t below a cap; a global slack softens a terminal constraint."""
    ll = _follower()
    prob = bl.BilevelProblem(name="staged")
    prev = prob.parameter("x0", value=1.0)
    xs, us, hs = [], [], []
    for t in range(T):
        with prob.stage(t):
            u = prob.variable(f"u{t}", lb=-1, ub=1)
            x = prob.variable(f"x{t + 1}")
            prob.equal(x - prev - 0.5 * u, name=f"dyn{t}")
            h = prob.add_lower_level(ll, ca.vertcat(prev, 0.6), name=f"f{t}")
        xs.append(x)
        us.append(u)
        hs.append(h)
        prev = x
    slack = prob.variable("slack", lb=0)
    prob.subject_to(xs[-1] - slack, ub=0.2, name="terminal")
    prob.minimize(sum(ca.sumsqr(x) + 0.1 * u**2 + (h.y - 0.8) ** 2
                      for x, u, h in zip(xs, us, hs, strict=True)) + 10 * slack)
    return prob, xs, us, hs, slack


def test_to_mpcc_writes_the_declared_stages():
    prob, xs, us, hs, slack = _staged_problem()
    m = prob.to_mpcc()
    for t in range(T):
        for sym in (xs[t], us[t], hs[t].y, hs[t].lam):
            assert np.all(m.stages.variables[prob.index_of(sym)] == t)
    assert m.stages.variables[prob.index_of(slack)] == -1
    assert m.stages.n_stages == T
    # rows: dyn_t of stage t, the terminal row global, each follower's stationarity row its stage
    np.testing.assert_array_equal(m.stages.rows, [0, 1, 2, 3, -1, 0, 1, 2, 3])
    np.testing.assert_array_equal(m.stages.pairs, np.repeat(np.arange(T), 2))
    np.testing.assert_array_equal(m.stages.sizes("variables"), [5] * T)


def test_the_solver_shifts_primal_dual_and_branch_as_declared():
    prob, xs, us, hs, slack = _staged_problem()
    solver = bl.BilevelSolver(prob)
    res = solver.solve()
    assert res.success
    sh = solver.shift(res)
    assert sh.status == "shifted" and sh.certificate is None
    for t in range(T):
        src = min(t + 1, T - 1)
        for sym in (xs, us):
            assert sh.value(sym[t]) == res.value(sym[src])
        for part in ("y", "lam"):
            np.testing.assert_array_equal(sh.value(getattr(hs[t], part)),
                                          res.value(getattr(hs[src], part)))
    assert sh.value(slack) == res.value(slack)
    # multipliers of g's rows: layout [dyn_0..dyn_3, terminal, stationarity_0..3]
    lam, lam_sh = res.mpcc_result.solution.lam_g, sh.mpcc_result.solution.lam_g
    for block in (0, T + 1):
        np.testing.assert_array_equal(lam_sh[block:block + T],
                                      np.append(lam[block + 1:block + T], lam[block + T - 1]))
    assert lam_sh[T] == lam[T]
    # the NLP point: its MPCC part is the shifted w; every vector of it moved stage by stage
    ms = solver.mpcc_solver
    nlp_map = ms.relaxed.stages
    np.testing.assert_array_equal(sh.mpcc_result.x[: ms.mpcc.n_w], sh.w)
    n_w = ms.mpcc.n_w
    for name, over, start in (("x", "variables", n_w), ("lam_x", "variables", 0),
                              ("lam_g", "rows", 0)):
        old, new = getattr(res.mpcc_result, name), getattr(sh.mpcc_result, name)
        for t in [*range(T), -1]:
            src = -1 if t < 0 else min(t + 1, T - 1)
            i, j = nlp_map.indices(t, over), nlp_map.indices(src, over)
            np.testing.assert_array_equal(new[i[i >= start]], old[j[i >= start]])


def test_the_fill_callback_writes_the_last_stage_by_expression():
    prob, xs, us, hs, _ = _staged_problem()
    solver = bl.BilevelSolver(prob, certify=False)
    res = solver.solve()

    def fill(w):
        w[prob.index_of(us[-1])] = 0.0
        w[prob.index_of(xs[-1])] = w[prob.index_of(xs[-2])]  # one step with u = 0

    sh = solver.shift(res, fill=fill)
    assert sh.value(us[-1]) == 0.0 and sh.value(xs[-1]) == res.value(xs[-1])
    assert sh.value(us[-2]) == res.value(us[-1])
    np.testing.assert_array_equal(sh.mpcc_result.x[: solver.mpcc.n_w], sh.w)
    np.testing.assert_array_equal(sh.mpcc_result.z[: solver.mpcc.n_w], sh.w)
    with pytest.raises(bl.DeclarationError, match="fill callback returned shape"):
        solver.shift(res, fill=lambda w: w[:3])
    with pytest.raises(bl.DeclarationError, match="must be finite"):
        solver.shift(res, fill=lambda w: np.full_like(w, np.nan))


def test_a_shifted_active_set_answer_keeps_the_branch_nlp_point():
    prob, xs, _, _, _ = _staged_problem()
    solver = bl.BilevelSolver(prob, certify=False)
    ms = solver.mpcc_solver
    first = ms.solve_active_set(None, solver.solve().w)
    assert first.success
    sh = ms.shift(first)
    assert sh.x.size == first.x.size and sh.lam_g.size == first.lam_g.size
    np.testing.assert_array_equal(sh.x[: ms.mpcc.n_w], ms.mpcc.stages.shift(first.w))
    x1 = first.w[prob.index_of(xs[0])]  # the MPC's next state: where u_0 took x_0
    nxt = ms.solve_active_set(x1, sh.w)
    assert nxt.success


def test_stages_in_mpcc_files_are_optional(tmp_path):
    v = ca.SX.sym("v", 3)
    stages = bl.StageMap([0, 1, -1], [1], [0])
    m = bl.MPCC(w=v, f=ca.sumsqr(v), G=v[0], H=v[1] - v[0], g=v[1] + v[2], lbg=-1, ubg=1,
                stages=stages, name="filed")
    m.to_json(tmp_path / "a.json")
    data = json.loads((tmp_path / "a.json").read_text())
    assert data["stages"] == {"variables": [0, 1, -1], "rows": [1], "pairs": [0]}
    back = bl.MPCC.from_json(tmp_path / "a.json")
    np.testing.assert_array_equal(back.stages.variables, [0, 1, -1])
    del data["stages"]
    (tmp_path / "b.json").write_text(json.dumps(data))
    assert not bl.MPCC.from_json(tmp_path / "b.json").stages.staged
    unstaged = bl.MPCC(w=v, f=ca.sumsqr(v), G=v[0], H=v[1])
    unstaged.to_json(tmp_path / "c.json")
    assert "stages" not in json.loads((tmp_path / "c.json").read_text())
    data["stages"] = {"variables": [0, 1], "rows": [1], "pairs": [0]}
    (tmp_path / "d.json").write_text(json.dumps(data))
    with pytest.raises(bl.MPCCFormatError, match=r"d.json: key 'stages'.*2 variables.*3"):
        bl.MPCC.from_json(tmp_path / "d.json")
    data["stages"] = {"variables": [0, 1.5, -1], "rows": [1], "pairs": [0]}
    (tmp_path / "e.json").write_text(json.dumps(data))
    with pytest.raises(bl.MPCCFormatError, match=r"variables\[1\] = 1.5"):
        bl.MPCC.from_json(tmp_path / "e.json")


# --- bad declarations -----------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [-1, 1.5, True, "0", None])
def test_a_stage_must_be_a_nonnegative_integer(bad):
    prob = bl.BilevelProblem(name="p")
    with pytest.raises(bl.DeclarationError, match="stage"):
        with prob.stage(bad):
            pass
    if bad is not None:
        with pytest.raises(bl.DeclarationError, match=f"got {bad!r}"):
            prob.variable("x", stage=bad)


def test_stage_blocks_do_not_nest_and_keywords_must_agree():
    prob = bl.BilevelProblem(name="p")
    with prob.stage(1):
        with prob.stage(1):  # the same stage again is harmless
            prob.variable("a")
        with pytest.raises(bl.DeclarationError, match=r"stage\(2\) inside stage\(1\)"):
            with prob.stage(2):
                pass
        with pytest.raises(bl.DeclarationError, match=r"variable 'b' declared with stage=0 "
                                                      r"inside stage\(1\)"):
            prob.variable("b", stage=0)
    c = prob.variable("c", stage=2)  # a keyword outside any block
    assert prob.to_mpcc().stages.variables[prob.index_of(c)] == 2


def test_a_row_that_couples_distant_stages_is_refused_by_name():
    prob = bl.BilevelProblem(name="p")
    with prob.stage(0):
        a = prob.variable("a")
    with prob.stage(2):
        b = prob.variable("b")
    prob.subject_to(a + b, ub=1, name="global_link")  # global rows may couple anything
    prob.to_mpcc()
    with prob.stage(0):
        prob.subject_to(a - b, ub=1, name="link")
    with pytest.raises(bl.DeclarationError,
                       match=r"constraint 'link' \(entry 0\) \(stage 0\) uses 'b' of stage 2"):
        prob.to_mpcc()


def test_a_lower_level_that_couples_distant_stages_is_refused_by_name():
    prob = bl.BilevelProblem(name="p")
    with prob.stage(0):
        a = prob.variable("a")
    prob.add_lower_level(_follower(), ca.vertcat(a, 1.0), name="far", stage=3)
    with prob.stage(1):
        prob.variable("filler")
    with pytest.raises(bl.DeclarationError, match=r"lower level 'far' \(stage 3\) uses 'a' of "
                                                  r"stage 0"):
        prob.to_mpcc()


def test_an_mpcc_stage_map_is_checked_at_construction():
    v = ca.SX.sym("v", 3)
    kw = dict(w=v, f=ca.sumsqr(v), G=v[0], H=v[2], g=v[0] + v[2], lbg=-1, ubg=1, name="m")
    with pytest.raises(bl.DeclarationError, match="m: the stage map has 2 variables, the "
                                                  "problem 3"):
        bl.MPCC(**kw, stages=bl.StageMap([0, 1], [0], [0]))
    with pytest.raises(bl.DeclarationError, match=r"variables\[2\] = -2.0"):
        bl.StageMap([0, 1, -2], [0], [0])
    with pytest.raises(bl.DeclarationError, match=r"m: row 0 of g \(stage 0\) uses w\[2\] "
                                                  r"\(v_2\) of stage 2"):
        bl.MPCC(**kw, stages=bl.StageMap([0, 1, 2], [0], [-1]))
    with pytest.raises(bl.DeclarationError, match=r"m: pair 0 \(stage 2\) uses w\[0\] "):
        bl.MPCC(**kw, stages=bl.StageMap([0, 1, 2], [-1], [2]))
    with pytest.raises(bl.DeclarationError, match="must be a StageMap"):
        bl.MPCC(**kw, stages={"variables": [0, 1, 2]})


def test_shifting_needs_stages_of_equal_size():
    v = ca.SX.sym("v", 3)
    uneven = bl.StageMap([0, 1, 1], [], [])
    with pytest.raises(bl.DeclarationError, match=r"stage 1 has 2 variables, stage 0 has 1.*"
                                                  r"\[1, 2\]"):
        uneven.shift(np.zeros(3))
    with pytest.raises(bl.DeclarationError, match="nothing is staged"):
        bl.StageMap.unstaged(3, 0, 0).shift(np.zeros(3))
    with pytest.raises(bl.DeclarationError, match="expects a vector of 3 entries"):
        bl.StageMap([0, 1, -1], [], []).shift(np.zeros(4))
    with pytest.raises(bl.DeclarationError, match="unknown kind 'cols'"):
        bl.StageMap([0, 1, -1], [], []).shift(np.zeros(3), "cols")
    # a stage without rows next to stages with one: the dual shift says so
    prob = bl.BilevelProblem(name="p")
    for t in range(2):
        with prob.stage(t):
            x = prob.variable(f"x{t}")
    with prob.stage(0):
        prob.subject_to(x, ub=1.0)
    solver = bl.BilevelSolver(prob, certify=False)
    res = solver.solve()
    with pytest.raises(bl.DeclarationError, match="stage 1 has 0 rows, stage 0 has 1"):
        solver.shift(res)
    del v


def test_a_realtime_answer_shifts_with_its_branch():
    prob, xs, _, _, _ = _staged_problem()
    solver = bl.BilevelSolver(prob, certify=False)
    rt = solver.solve_realtime(None, solver.solve().w)
    assert rt.success
    sh = solver.shift(rt)
    # two pairs per stage (each follower's "cap" and "floor"), stage by stage
    branch = rt.mpcc_result.g_fixed.reshape(T, 2)
    np.testing.assert_array_equal(sh.mpcc_result.g_fixed.reshape(T, 2),
                                  np.vstack([branch[1:], branch[-1:]]))
    assert sh.mpcc_result.x.size == rt.mpcc_result.x.size
    x1 = rt.value(xs[0])  # the state u_0 leads to: the next call's parameter
    nxt = solver.solve_realtime(x1, warm=sh)
    assert nxt.success


def test_a_kernel_declared_in_a_stage_takes_it_for_its_outputs_and_rows():
    a = ca.SX.sym("a", 2)
    K = ca.Function("k", [a], [ca.vertcat(ca.sumsqr(a), a[0] * a[1])])
    prob = bl.BilevelProblem(name="kern")
    outs = []
    for t in range(2):
        with prob.stage(t):
            v = prob.variable(f"v{t}", 2)
            outs.append(prob.kernel(K, [v], name=f"rows_{t}")[0])
    m = prob.to_mpcc()
    for t, (z, kb) in enumerate(zip(outs, m.kernels, strict=True)):
        assert np.all(m.stages.variables[prob.index_of(z)] == t)
        assert np.all(m.stages.rows[kb.rows] == t)
    with pytest.raises(bl.DeclarationError, match=r"kernel 'late' declared with stage=3 inside "
                                                  r"stage\(1\)"):
        with prob.stage(1):
            prob.kernel(K, [v], name="late", stage=3)
