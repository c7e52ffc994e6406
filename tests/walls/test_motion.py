"""Moving walls (``emps.walls.motion``): the motion laws against their formulas, the rigid
placement against geometry (distances kept, velocity and acceleration the time derivatives of
the position), and a run with a moving paddle: its particles where the law puts them, lists equal
to brute force while it moves, the viscous term and the wall pressure seeing its motion, bit-identical
resume, and bad motion input as one line with exit 2."""

import math

import numpy as np
import pytest

import emps
from emps.case.schema import CaseError, load_case
from emps.cli import main
from emps.runtime import checkpoint
from emps.runtime.simulation import Simulation
from emps.walls.motion import body_states, goring, motion_law, motion_tables, place_moving

from oracle import check_lists_exact as _check_exact

G = [0.0, -9.8]
FLUME = {
    "case": {"name": "flume", "dim": 2}, "time": {"end": 0.3}, "resolution": {"l0": 0.02},
    "geometry": {"tank": [1.2, 0.4], "fluid": [{"min": [0.18, 0.0], "max": [1.2, 0.16]}],
                 "obstacles": [{"name": "paddle", "min": [0.1, 0.0], "max": [0.16, 0.36]}]},
    "motion": [{"part": "paddle", "kind": "piston", "stroke": 0.06, "period": 0.6, "ramp": 0.2}],
    "output": {"vtu": False, "snapshots": False, "animation": False, "forces": ["paddle"]},
    "neighbours": {"interval": 40, "skin": 0.3},
}


def _law(**kw):
    from emps.case.schema import MotionCfg
    d = len(kw.get("direction", G))
    return motion_law(MotionCfg(**{"part": "p", **kw}), d, G if d == 2 else [0.0, 0.0, -9.8])


def test_piston_law_is_the_ramped_sine_and_its_derivatives():
    """s(t) = S/2 sin(2 pi t/T) after the ramp; s', s'' its derivatives: central differences at
    h = 1e-5 s agree to O(h^2) (~1e-9 of the amplitude's scale), and the ramp starts from rest."""
    law = _law(kind="piston", stroke=0.1, period=1.0, ramp=0.5, start=0.2)
    t = np.linspace(0.0, 3.0, 301)
    s, th, s1, th1, s2, th2 = law.sample(t)
    late = t > 0.7
    assert np.allclose(s[late, 0], 0.05 * np.sin(2 * math.pi * (t[late] - 0.2)), atol=1e-15)
    assert np.all(s[t <= 0.2] == 0) and np.all(s1[t <= 0.2] == 0) and np.all(th == 0)
    h = 1e-5
    sp, _, s1p, _, _, _ = law.sample(t + h)
    sm, _, s1m, _, _, _ = law.sample(t - h)
    inside = (np.abs(t - 0.2) > 2 * h) & (np.abs(t - 0.7) > 2 * h)  # (s'' jumps where the ramp ends)
    assert np.allclose(((sp - sm) / (2 * h))[inside], s1[inside], atol=1e-8)
    assert np.allclose(((s1p - s1m) / (2 * h))[inside], s2[inside], atol=1e-6)


def test_goring_path_satisfies_its_ode_and_has_goring_s_stroke():
    """The closed-form path solves X' = c eta / (d + eta) (its differences, to O(h^2)); X'' is the derivative of
    X' (central differences, to 1e-6 of its scale); the stroke is Goring's S = 2H/(kd) =
    sqrt(16 H d / 3) but for the tails of sech^2 beyond +-(3.8 + H/d) (observed 0.1 % short:
    within 0.5 %); after T_G the paddle holds, at rest."""
    H, d, g = 0.04, 0.2, 9.8
    path, T = goring(H, d, g)
    k, c = math.sqrt(3 * H / (4 * d ** 3)), math.sqrt(g * (d + H))
    tau = np.linspace(0, T, 200001)
    X, v, a = path(tau)
    eta = H / np.cosh(k * (c * (tau - T / 2) - X)) ** 2
    # the closed form solves the ODE: its central differences (O(h^2), h = T/2e5) are c eta/(d + eta)
    assert np.allclose(np.gradient(X, tau)[2:-2], (c * eta / (d + eta))[2:-2], rtol=0, atol=1e-8 * np.abs(v).max())
    assert np.allclose(v[1:-1], (c * eta / (d + eta))[1:-1], rtol=1e-12, atol=0)
    assert np.allclose(np.gradient(v, tau)[2:-2], a[2:-2], atol=1e-6 * np.abs(a).max())
    assert X[-1] == pytest.approx(math.sqrt(16 * H * d / 3), rel=5e-3)
    assert X[-1] < math.sqrt(16 * H * d / 3)
    after = path(np.array([T + 0.5]))
    assert after[0][0] == X[-1] and after[1][0] == 0.0


def test_file_law_interpolates_and_holds(tmp_path):
    """A CSV with a linear x(t): the spline is exact (velocity 0.1 m/s, no acceleration); before
    the first and after the last row the part holds, at rest."""
    f = tmp_path / "m.csv"
    f.write_text("t,x,z\n0,0,0\n1,0.1,0\n2,0.2,0\n3,0.3,0\n")
    law = _law(kind="file", file=str(f))
    t = np.array([-1.0, 0.5, 1.5, 2.5, 4.0])
    s, th, s1, th1, s2, th2 = law.sample(t)
    assert np.allclose(s[:, 0], [0.0, 0.05, 0.15, 0.25, 0.3], atol=1e-15)
    assert np.allclose(s1[1:4, 0], 0.1, atol=1e-14) and s1[0, 0] == 0 and s1[4, 0] == 0
    assert np.allclose(s2[:, 0], 0.0, atol=1e-13)


def test_table_interpolation_returns_the_samples_and_holds_at_the_end():
    law = _law(kind="piston", stroke=0.1, period=1.0)
    tab, meta = motion_tables([law], 2.0)
    h = meta[0, 0]
    for k in (0, 17, 1500):
        assert np.array_equal(body_states(tab, meta, k * h)[0], tab[0, k])
    mid = body_states(tab, meta, 17.5 * h)[0]
    assert np.allclose(mid, 0.5 * (tab[0, 17] + tab[0, 18]), rtol=1e-14, atol=1e-18)
    assert np.array_equal(body_states(tab, meta, 1e6)[0], tab[0, int(meta[0, 1]) - 1])


@pytest.mark.parametrize("d", [2, 3])
def test_rigid_placement_keeps_distances_and_differentiates(d):
    """A flap turning about its hinge (3D: a tilted axis) while sliding: distances between its
    particles stay as at rest (to 1e-14 m), and the placed velocity and acceleration are the
    central differences of the placed positions over one table step (O(h^2 w^2) ~ 1e-4 relative:
    bound 2e-3)."""
    from emps.case.schema import MotionCfg

    rng = np.random.default_rng(1)
    ref = np.zeros((3, 40))
    ref[:d] = rng.uniform(0, 0.3, (d, 40))
    kw = {"axis": [0.3, 1.0, 0.2]} if d == 3 else {}
    m = MotionCfg(part="p", kind="flap", angle=30.0, period=0.8, ramp=0.1, hinge=[0.1] * d, **kw)
    grav = G if d == 2 else [0.0, 0.0, -9.8]
    law = motion_law(m, d, grav)
    law2 = _law(kind="piston", stroke=0.2, period=0.8, direction=[1.0] + [0.5] * (d - 1))  # (same table step)
    tab1, meta1 = motion_tables([law], 2.0)
    tab2, _ = motion_tables([law2], 2.0)
    tab = tab1.copy()
    n = min(tab1.shape[1], tab2.shape[1])
    tab[0, :n, [0, 1, 2, 4, 5, 6, 8, 9, 10]] = tab2[0, :n, [0, 1, 2, 4, 5, 6, 8, 9, 10]]  # both motions at once

    def placed(t):
        X, U = np.zeros((d, 40)), np.zeros((d, 40))
        acc = np.zeros((d, 40))
        mv = (np.arange(40, dtype=np.int64), np.zeros(40, np.int64), ref, np.zeros((d, 40)), tab, meta1, acc)
        place_moving(d, X, U, mv, t, 0)
        return X, U, acc.copy()

    t = 0.6321
    X, U, A = placed(t)
    dist = lambda Y: np.linalg.norm(Y[:, :, None] - Y[:, None, :], axis=0)
    assert np.allclose(dist(X), dist(ref[:d]), atol=1e-14)
    # (the table is linear between samples: differences over whole samples, O(hs^2) ~ 1e-3 relative)
    hs = meta1[0, 0]
    (Xp, Up, _), (Xm, Um, _) = placed(t + hs), placed(t - hs)
    assert np.allclose((Xp - Xm) / (2 * hs), U, atol=2e-3 * np.abs(U).max())
    assert np.allclose((Up - Um) / (2 * hs), A, atol=2e-3 * np.abs(A).max())
    assert np.abs(U).max() > 0.1 and np.abs(A).max() > 1.0


def _flume(**over):
    return load_case({**FLUME, **over})


def test_moving_paddle_sits_where_its_law_puts_it_and_lists_stay_exact():
    """Every 200 steps of a piston run: the paddle's wall and dummy particles are at x0 + s(t) with
    the velocity s'(t) (the table's values at the engine's t, exactly), the other walls where they
    were; the lists equal brute force at the build positions (moving walls re-binned)."""
    sim = Simulation(_flume())
    p, eng = sim.particles, sim.engine
    slot = eng.motion.slot
    assert len(slot) > 0
    rest = p.x.copy()
    still = np.setdiff1d(np.arange(p.n_fluid, p.n_total), slot)
    moved = 0.0
    for _ in range(6):
        sim.advance_engine(math.inf, max_steps=200)
        st = body_states(eng.motion.tab, eng.motion.meta, sim.t)[0]
        assert np.array_equal(p.x[slot, 0], rest[slot, 0] + st[0])
        assert np.array_equal(p.u[slot, 0], np.full(len(slot), st[4]))
        assert np.array_equal(p.x[still], rest[still]) and not p.u[still].any()
        assert _check_exact(sim) > 0
        moved = max(moved, abs(st[0]))
    assert moved > 0.01 and eng.early_builds > 0


def test_the_viscous_term_sees_the_wall_velocity():
    """Walls moving with the fluid exert no viscous force: a fluid at rest with every particle
    (fluid and walls) moving at the same velocity has a zero Laplacian, the wall sum included."""
    from emps.physics.operators import laplacian_row

    sim = Simulation(_flume(motion=[]))
    eng, p = sim.engine, sim.particles
    eng.rebuild()
    U = np.zeros_like(p.ut)
    U[0, :] = 0.37
    i = int(np.argmin(np.abs(p.xt[0, : p.n_fluid] - 0.2) + np.abs(p.xt[1, : p.n_fluid] - 0.01)))  # by the paddle
    a = i * eng.stride
    assert eng.cnt[1, i] > eng.cnt[0, i]  # it has wall neighbours
    s = laplacian_row(2, 0, i, p.xt, U, eng.nbr, a, a + eng.cnt[0, i], a + eng.cnt[1, i], sim.params.re_laplacian,
                      sim.params.re_laplacian ** 2)
    assert abs(s[0]) < 1e-12 * 0.37 * 100 and s[1] == 0.0
    U[:, p.n_fluid:] = 0.0
    s0 = laplacian_row(2, 0, i, p.xt, U, eng.nbr, a, a + eng.cnt[0, i], a + eng.cnt[1, i], sim.params.re_laplacian,
                       sim.params.re_laplacian ** 2)
    assert s0[0] < -1.0  # walls at rest drag it


def test_a_moving_wall_carries_the_fluid_pressure_with_its_acceleration():
    """The wall pressure's carry uses g - a_w (the fluid at the wall moves with it: grad p =
    rho (g - a_w)): a floor accelerating upwards at 2 m/s^2 under fluid at a uniform 500 Pa reads
    more, by rho a_y times the kernel-mean height of its fluid neighbours above it (between 0 and
    re_grad); at rest the carry is the hydrostatic one."""
    from emps.stepper import passes

    sim = Simulation(_flume(motion=[]))
    eng, p = sim.engine, sim.particles
    eng.rebuild()
    nf = p.n_fluid
    P = np.zeros(p.n_total)
    P[:nf] = 500.0
    acc = np.zeros((2, p.n_wall))
    acc[0] = 3.0
    acc[1] = 2.0
    P_rest, P_acc = P.copy(), P.copy()
    passes.walls(2, eng.fields._replace(x2=p.xt, p=P_rest), eng.lists, eng.prm, np.zeros((2, 0)))
    passes.walls(2, eng.fields._replace(x2=p.xt, p=P_acc), eng.lists, eng.prm, acc)
    floor = [j for j in range(nf, p.n_list) if p.xt[1, j] < 0 and eng.cnt[0, j] > 0 and P_rest[j] > 0]
    j = floor[len(floor) // 2]
    diff = P_acc[j] - P_rest[j]
    assert 0 < diff < 1000 * 2.0 * sim.params.re_gradient


def test_resume_with_a_moving_wall_is_bit_identical(tmp_path):
    """A moving-paddle run stopped at step 130 and resumed equals the run done in one go."""
    over = {"time": {"end": 0.15}, "checkpoint": {"every_steps": 60}}
    ref = emps.run(_flume(**over), out=tmp_path / "ref")
    r = emps.run(_flume(**{**over, "time": {"end": 0.15, "max_steps": 130}}), out=tmp_path / "cut")
    files = checkpoint.checkpoint_files(tmp_path / "cut")
    files[-1].unlink()
    res = emps.resume(tmp_path / "cut", overrides={"time.max_steps": 0})
    assert res.status == "completed" and r.status == "completed"
    for name in ("probes.csv", "forces.csv"):
        assert (ref.out / name).read_text() == (res.out / name).read_text(), name
    a, b = checkpoint.load(checkpoint.checkpoint_files(ref.out)[-1]), checkpoint.load(checkpoint.checkpoint_files(res.out)[-1])
    for k in a.arrays:
        assert np.array_equal(a.arrays[k], b.arrays[k]), k


@pytest.mark.parametrize("motion,msg", [
    ({"part": "nope", "kind": "piston", "stroke": 0.1, "period": 1.0}, "key 'motion.0.part': unknown part 'nope'"),
    ({"part": "tank.left", "kind": "piston", "stroke": 0.1, "period": 1.0}, "key 'motion.0.part': the tank's faces"),
    ({"part": "paddle", "kind": "piston", "period": 1.0}, "key 'motion.0.stroke': a piston motion needs stroke"),
    ({"part": "paddle", "kind": "piston", "stroke": 0.1, "period": 1.0, "height": 0.1},
     "key 'motion.0.height': a piston motion does not take height"),
    ({"part": "paddle", "kind": "flap", "angle": 5.0, "period": 1.0}, "key 'motion.0.hinge': a flap motion needs hinge"),
    ({"part": "paddle", "kind": "piston", "stroke": 0.1, "period": 1.0, "direction": [1.0, 0, 0]},
     "key 'motion.0.direction': needs 2 components"),
    ({"part": "paddle", "kind": "solitary", "height": 0.2, "depth": 0.2}, "key 'motion.0': a solitary wave of height"),
    ({"part": "paddle", "kind": "file", "file": "missing.csv"}, "key 'motion.0.file': motion file"),
    ({"part": "paddle", "kind": "wobble"}, "key 'motion.0.kind'"),
])
def test_bad_motion_input_is_one_line_exit_2(motion, msg, tmp_path, capsys):
    case = {**FLUME, "motion": [motion]}
    with pytest.raises(CaseError) as e:
        load_case(case)
    assert str(e.value).startswith(msg), str(e.value)
    assert "\n" not in str(e.value)


def test_bad_motion_file_exits_2_from_the_command_line(tmp_path, capsys):
    f = tmp_path / "case.toml"
    (tmp_path / "m.csv").write_text("t,x\n0,0\n0,0.1\n")
    f.write_text('[case]\nname = "f"\n[geometry]\ntank = [1.0, 0.4]\n[[geometry.fluid]]\nmin = [0.3, 0]\n'
                 'max = [1.0, 0.1]\n[[geometry.obstacles]]\nname = "paddle"\nmin = [0.1, 0]\nmax = [0.2, 0.3]\n'
                 '[[motion]]\npart = "paddle"\nkind = "file"\nfile = "m.csv"\n')
    assert main(["run", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "motion.0.file" in err[0] and "must increase" in err[0]


def test_one_layer_wall_refuses_motion():
    with pytest.raises(CaseError, match="motion.0.*wall.model"):
        load_case({**FLUME, "wall": {"model": "one-layer"}, "output": {"vtu": False}})


def test_a_3d_flap_turns_about_its_hinge_with_exact_lists():
    """3D: a box flap hinged at its foot about the y axis, leaning towards +x first: after 150
    steps its particles are the rest positions turned by the law's angle about the hinge (to
    1e-12 m), the part above the hinge has moved towards +x, and the lists equal brute force."""
    case = load_case({
        "case": {"name": "flap3d", "dim": 3}, "fluid": {"gravity": [0.0, 0.0, -9.8]}, "resolution": {"l0": 0.03},
        "kernel": {"radius_density": 2.1, "radius_gradient": 2.1, "radius_laplacian": 2.1},
        "geometry": {"tank": [0.6, 0.18, 0.3], "fluid": [{"min": [0.2, 0.0, 0.0], "max": [0.6, 0.18, 0.12]}],
                     "obstacles": [{"name": "flap", "min": [0.1, 0.0, 0.0], "max": [0.16, 0.18, 0.27]}]},
        "motion": [{"part": "flap", "kind": "flap", "angle": 20.0, "period": 0.5, "ramp": 0.0,
                    "hinge": [0.13, 0.0, 0.0], "axis": [0.0, 1.0, 0.0]}],
        "output": {"vtu": False, "snapshots": False, "animation": False},
    })
    sim = Simulation(case)
    p, eng = sim.particles, sim.engine
    slot = eng.motion.slot
    rest = p.x[slot].copy()
    sim.advance_engine(math.inf, max_steps=150)
    th = body_states(eng.motion.tab, eng.motion.meta, sim.t)[0, 3]
    assert th > 0.05  # about +y (right-handed), the top towards +x is a positive angle
    c, s = math.cos(th), math.sin(th)
    r = rest - [0.13, 0.0, 0.0]
    want = np.stack([c * r[:, 0] + s * r[:, 2], r[:, 1], -s * r[:, 0] + c * r[:, 2]], axis=1) + [0.13, 0.0, 0.0]
    assert np.abs(p.x[slot] - want).max() < 1e-12
    top = rest[:, 2] > 0.2
    assert (p.x[slot][top, 0] > rest[top, 0] + 0.01).all()
    assert _check_exact(sim) > 0
