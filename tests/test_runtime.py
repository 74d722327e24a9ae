"""The streaming predictor: valid commands every tick, bad input handled, debounced events, smoothing."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from autoop.runtime import RuntimeConfig, StreamingPredictor, plan_together
from interface import HIGH, LOW, MODES, CommandFrame, behavior, behavior_id, mood_behavior_mask, quat_from_yaw
from interface.timing import DT
from model_factories import make_model, one_thread  # noqa: F401  (fixture)


def _pose(x, y, z, yaw):
    return np.concatenate([[x, y, z], quat_from_yaw(yaw)])


def _loud(model):
    """Scale the command head so raw outputs land far outside the channel ranges."""
    with torch.no_grad():
        model.network.command_head.weight.mul_(40.0)
        model.network.command_head.bias.add_(5.0)
    return model


def _force_behavior(model, name: str, mode: str):
    """Make the classifier heads predict ``name`` and ``mode`` with near certainty."""
    with torch.no_grad():
        for head, k in ((model.network.behavior_head, behavior_id(name)), (model.network.mode_head, MODES.index(mode))):
            head.weight.zero_()
            head.bias.fill_(-10.0)
            head.bias[k] = 10.0
    return model


@pytest.mark.parametrize("k", [None, 5, 1])
def test_never_emits_an_invalid_command_through_bad_input(k):
    model = _loud(make_model("ours", seed=1))
    rt = StreamingPredictor(model, "happy", RuntimeConfig(replan_every=k, seed=3))
    rng = np.random.default_rng(0)
    allowed = mood_behavior_mask("happy")
    robot = _pose(0, 0, 0.38, 0.3)
    bad_inputs = [None, np.full(7, np.nan), np.zeros(5), "junk", _pose(1, 2, 1.7, 0) * 3]  # last: non-unit quat
    for j in range(120):
        human = _pose(*rng.uniform(-2, 2, 2), 1.7, rng.uniform(-3, 3))
        if j % 7 == 3:
            human = bad_inputs[(j // 7) % len(bad_inputs)]
        r = robot if j % 11 != 5 else np.array([np.inf] * 7)
        frame = rt.step(j * DT, r, human)
        assert isinstance(frame, CommandFrame)
        assert np.all(frame.axes >= LOW) and np.all(frame.axes <= HIGH) and np.isfinite(frame.axes).all()
        assert frame.mode in MODES and frame.t == pytest.approx(j * DT)
        if frame.behavior is not None:
            assert allowed[behavior_id(frame.behavior)] and frame.mode in behavior(frame.behavior).modes
    s = rt.stats
    assert s.ticks == 120 and s.clamped_values > 0  # the loud head was clamped, not passed through
    assert s.bad_human == sum(1 for j in range(120) if j % 7 == 3 and bad_inputs[(j // 7) % 5] is not None)
    assert s.untracked >= s.bad_human and s.bad_robot == sum(1 for j in range(120) if j % 11 == 5)
    assert s.plans == (len(range(0, 120, k or 25)))


def test_first_robot_pose_must_be_good():
    rt = StreamingPredictor(make_model(), "default")
    with pytest.raises(ValueError, match="robot_pose: the first robot pose"):
        rt.step(0.0, np.full(7, np.nan), None)


def test_nonfinite_plan_gives_a_neutral_stand_and_is_counted():
    model = make_model()
    with torch.no_grad():
        model.network.command_head.bias.fill_(float("nan"))
    rt = StreamingPredictor(model, "default")
    frames = [rt.step(j * DT, _pose(0, 0, 0.38, 0), _pose(2, 0, 1.7, np.pi)) for j in range(3)]
    assert all(f.mode == "stand" and np.isfinite(f.axes).all() for f in frames)
    assert rt.stats.nonfinite_plans == 3  # retried every tick


def test_behavior_is_not_retriggered_by_overlapping_windows():
    model = _force_behavior(make_model(seed=2), "nod", "stand")
    rt = StreamingPredictor(model, "default", RuntimeConfig(replan_every=5))
    times = []
    for j in range(250):  # 5 s, a plan every 0.1 s, each predicting "nod"
        f = rt.step(j * DT, _pose(0, 0, 0.38, 0), _pose(2, 0, 1.7, np.pi))
        if f.behavior:
            times.append(f.t)
    gap = max(behavior("nod").duration, 25 * DT)
    assert len(times) >= 3 and np.all(np.diff(times) >= gap - 1e-9)
    assert np.all(np.diff(times) < gap + 5 * DT + 1e-9)  # fires again as soon as allowed
    assert rt.stats.behaviors == {"nod": len(times)} and rt.stats.behaviors_debounced > 0


def test_stand_only_behavior_is_dropped_in_a_walking_window():
    model = _force_behavior(make_model(seed=2), "bow", "walk")  # bow is stand-only
    rt = StreamingPredictor(model, "default")
    out = [rt.step(j * DT, _pose(0, 0, 0.38, 0), _pose(2, 0, 1.7, np.pi)) for j in range(60)]
    assert all(f.behavior is None and f.mode == "walk" for f in out)
    assert rt.stats.behaviors_dropped_for_mode == rt.stats.plans == 3


def test_smoothing_joins_plan_boundaries():
    def boundary_jumps(sigma):
        rt = StreamingPredictor(_loud(make_model(seed=4)), "default", RuntimeConfig(smoothing_sigma=sigma, seed=1))
        # keep raw outputs inside the ranges so the clamp does not hide the jumps
        with torch.no_grad():
            rt.model.network.command_head.weight.mul_(1 / 400.0)
            rt.model.network.command_head.bias.sub_(5.0)
        axes = np.stack([rt.step(j * DT, _pose(0, 0, 0.38, 0), _pose(2, 0, 1.7, np.pi)).axes for j in range(200)])
        d = np.abs(np.diff(axes, axis=0)).sum(axis=1)
        at = np.arange(25, 200, 25) - 1  # the step into each new plan
        return d[at].mean(), d.mean()

    raw_jump, raw_all = boundary_jumps(0.0)
    smooth_jump, smooth_all = boundary_jumps(2.0)
    # sigma 2 removes roughly half of the boundary jump of an untrained model; the ratio varies with the
    # random weights (0.48-0.72 over init seeds 0-4, either history layout), hence the margin
    assert smooth_jump < 0.75 * raw_jump and smooth_all < raw_all


def test_blending_spreads_the_jump_into_a_new_plan_over_its_first_frames():
    def run(blend, stored=0):
        model = make_model(seed=4)
        model.config = model.network.config = replace(model.config, blend_frames=stored)
        rt = StreamingPredictor(model, "default", RuntimeConfig(smoothing_sigma=0.0, blend_frames=blend, seed=1))
        return np.stack([rt.step(j * DT, _pose(0, 0, 0.38, 0), _pose(2, 0, 1.7, np.pi)).axes for j in range(50)])

    raw, blended = run(0), run(5)
    # the checkpoint's stored default is used when the runtime does not set it, and the runtime's wins
    np.testing.assert_array_equal(run(None, stored=5), blended)
    np.testing.assert_array_equal(run(0, stored=5), raw)
    inside = np.all((raw > LOW) & (raw < HIGH) & (blended > LOW) & (blended < HIGH), axis=0)
    assert inside.sum() >= 8  # channels the clamp does not touch (it would hide the shift)
    raw, blended = raw[:, inside], blended[:, inside]
    # the first plan has nothing sent before it; the second is the same sample (same history and noise)
    np.testing.assert_array_equal(raw[:25], blended[:25])
    jump = raw[24] - raw[25]  # the last command sent minus the new plan's first frame
    assert np.abs(jump).max() > 1e-2
    for j in range(5):  # frame j of the plan moves by (L - j) / (L + 1) of the jump
        np.testing.assert_allclose(blended[25 + j], raw[25 + j] + jump * (5 - j) / 6, atol=1e-6)
    np.testing.assert_allclose(blended[30:], raw[30:], atol=1e-6)  # then the plan itself
    assert np.abs(blended[25] - blended[24]).max() < np.abs(raw[25] - raw[24]).max() / 3


def test_a_checkpoint_without_blend_frames_reads_as_before_and_bad_values_are_refused():
    from autoop.model.config import ModelConfig

    doc = ModelConfig().to_dict()
    del doc["blend_frames"]
    assert ModelConfig.from_dict(doc).blend_frames == 0
    for bad in (-1, True, 2.5, "3"):
        with pytest.raises(ValueError, match="blend_frames"):
            ModelConfig(blend_frames=bad)


def test_the_sampler_variance_is_the_checkpoints_unless_the_runtime_sets_it():
    from autoop.model.config import ModelConfig
    from autoop.model.diffusion import SAMPLER_VARIANCES

    def run(variance, stored="posterior"):
        model = make_model(seed=4)
        model.config = model.network.config = replace(model.config, sampler_variance=stored)
        rt = StreamingPredictor(model, "default", RuntimeConfig(sampler_variance=variance, seed=1))
        return rt, np.stack([rt.step(j * DT, _pose(0, 0, 0.38, 0), _pose(2, 0, 1.7, np.pi)).axes for j in range(30)])

    (rt_post, post), (rt_beta, beta) = run(None), run("beta")
    assert rt_post.sampler_variance == "posterior" and rt_beta.sampler_variance == "beta"
    assert not np.allclose(post, beta, atol=1e-3)
    np.testing.assert_array_equal(run(None, stored="beta")[1], beta)
    np.testing.assert_array_equal(run("posterior", stored="beta")[1], post)
    # a checkpoint written before the setting reads as the posterior variance; bad values are refused
    doc = ModelConfig().to_dict()
    del doc["sampler_variance"]
    assert ModelConfig.from_dict(doc).sampler_variance == "posterior"
    for bad in ("ddim", "", 1, None):
        with pytest.raises(ValueError, match="sampler_variance"):
            ModelConfig(sampler_variance=bad)
    for bad in ("ddim", "", 1):
        with pytest.raises(ValueError, match="sampler_variance"):
            RuntimeConfig(sampler_variance=bad)
    # the CLI's choices are the sampler's
    from autoop.cli.main import build_parser

    opts = {a.dest: a for a in build_parser()._subparsers._group_actions[0].choices["eval"]._actions}
    assert tuple(opts["sampler_variance"].choices) == SAMPLER_VARIANCES


def test_the_sampler_temperature_is_the_checkpoints_unless_the_runtime_sets_it():
    from autoop.cli.args import SAMPLER_TEMPERATURE
    from autoop.model.config import ModelConfig
    from autoop.model.diffusion import MAX_TEMPERATURE

    def run(tau, stored=1.0, seed=1):
        model = make_model(seed=4)
        model.config = model.network.config = replace(model.config, sampler_temperature=stored)
        rt = StreamingPredictor(model, "default", RuntimeConfig(sampler_temperature=tau, seed=seed))
        return rt, np.stack([rt.step(j * DT, _pose(0, 0, 0.38, 0), _pose(2, 0, 1.7, np.pi)).axes for j in range(30)])

    (rt_one, one), (rt_zero, zero) = run(None), run(0.0)
    assert rt_one.sampler_temperature == 1.0 and rt_zero.sampler_temperature == 0.0
    assert not np.allclose(one, zero, atol=1e-3)
    np.testing.assert_allclose(run(0.0, seed=7)[1], zero, atol=1e-5)  # deterministic: the seed does not matter
    np.testing.assert_array_equal(run(None, stored=0.0)[1], zero)
    np.testing.assert_array_equal(run(1.0, stored=0.0)[1], one)
    doc = ModelConfig().to_dict()
    del doc["sampler_temperature"]
    assert ModelConfig.from_dict(doc).sampler_temperature == 1.0  # checkpoints before the setting
    for bad in (-1.0, 3.0, float("inf"), "1", None):
        with pytest.raises(ValueError, match="sampler_temperature"):
            ModelConfig(sampler_temperature=bad)
    for bad in (-1.0, 3.0, float("nan")):
        with pytest.raises(ValueError, match="sampler_temperature"):
            RuntimeConfig(sampler_temperature=bad)
    # the CLI's range is the sampler's
    assert SAMPLER_TEMPERATURE.high == MAX_TEMPERATURE and SAMPLER_TEMPERATURE.low == 0.0


def test_same_seed_same_stream_and_reset_restarts_it():
    def run(rt):
        return np.stack([rt.step(j * DT, _pose(0, 0, 0.38, 0), _pose(2, 1, 1.7, 0)).axes for j in range(60)])

    a = StreamingPredictor(make_model(), "shy", RuntimeConfig(seed=7))
    first = run(a)
    a.reset()
    assert np.array_equal(first, run(a))
    b = StreamingPredictor(make_model(), "shy", RuntimeConfig(seed=8))
    assert not np.array_equal(first, run(b))


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="replan_every"):
        RuntimeConfig(replan_every=0)
    for bad in (-1, True, 2.5):
        with pytest.raises(ValueError, match="blend_frames"):
            RuntimeConfig(blend_frames=bad)
    with pytest.raises(ValueError, match="longer than the model's window"):
        StreamingPredictor(make_model(), "default", RuntimeConfig(replan_every=26))
    with pytest.raises(LookupError, match="mood"):
        StreamingPredictor(make_model(), "grumpy")


class _Slow:
    """Wraps a model's predict with an injected latency (s), to play a model that misses its deadline."""

    def __init__(self, model, delay):
        self.model, self.delay = model, delay
        self._predict = model.predict

    def __enter__(self):
        import time

        def slow(*a, **k):
            time.sleep(self.delay)
            return self._predict(*a, **k)

        self.model.predict = slow
        return self.model

    def __exit__(self, *exc):
        del self.model.predict


def _paced(rt, ticks, robot=None, human=None):
    """Run ``rt`` at real 50 Hz; return (frames, worst wall time of one step call in s)."""
    import time

    robot = _pose(0, 0, 0.38, 0) if robot is None else robot
    human = _pose(2, 0, 1.7, np.pi) if human is None else human
    frames, worst = [], 0.0
    start = time.perf_counter()
    for j in range(ticks):
        t0 = time.perf_counter()
        frames.append(rt.step(j * DT, robot, human))
        worst = max(worst, time.perf_counter() - t0)
        time.sleep(max(0.0, start + (j + 1) * DT - time.perf_counter()))
    return frames, worst


def test_async_runtime_never_blocks_on_a_late_model_and_resumes():
    model = make_model(seed=5)
    rt = StreamingPredictor(model, "default", RuntimeConfig(asynchronous=True, replan_every=10))
    try:
        _paced(rt, 5)  # first plan (synchronous) and a few ticks at full speed
        with _Slow(model, 0.3):  # 15 frames late: the plan (N = 25) runs out before the next arrives
            frames, worst = _paced(rt, 40)
        assert worst < 0.1  # the 50 Hz loop never waited the 0.3 s
        assert any(f is None for f in frames) and rt.stats.no_command_ticks > 0
        assert all(f is None or isinstance(f, CommandFrame) for f in frames)
        frames, _ = _paced(rt, 30)  # the model is fast again: commands resume
        assert all(f is not None for f in frames[-15:])
        assert rt.stats.plans >= 4
    finally:
        rt.close()


def test_async_plan_arriving_after_its_window_is_dropped():
    model = make_model(seed=5)
    rt = StreamingPredictor(model, "default", RuntimeConfig(asynchronous=True))
    try:
        _paced(rt, 1)
        with _Slow(model, 0.7):  # longer than the whole 0.5 s window
            _paced(rt, 70)
        assert rt.stats.late_plans >= 1
    finally:
        rt.close()


def test_async_none_brings_the_robot_to_a_safe_stand_through_its_adapter():
    import threading

    import embodiments
    from autoop.eval.plots import static_human_episode
    from autoop.eval.rollout import ModelPolicy, rollout

    model = make_model(seed=6)
    predict, release, calls = model.predict, threading.Event(), []

    def hangs_after_the_first(*a, **k):  # a model that stops answering after its first plan
        calls.append(1)
        if len(calls) > 1:
            release.wait()
        return predict(*a, **k)

    model.predict = hangs_after_the_first
    robot = embodiments.make("bdx")
    policy = ModelPolicy(model, RuntimeConfig(asynchronous=True))
    try:
        r = rollout(robot, static_human_episode("default", 2.0), policy, seed=0)
    finally:
        release.set()
        policy.predictor.close()
        robot.close()
    assert not r.fell
    assert policy.predictor.stats.no_command_ticks >= 100 - 25  # after the first window: nothing sent
    assert r.modes[-1] == "stand"  # the adapter's safety layer stood the robot up (dead-man timeout)


@pytest.mark.parametrize("k", [None, 7])
def test_predictors_planning_together_send_what_each_sends_alone(k):
    """begin/end with plan_together (one batched model call for several episodes) gives the same commands
    as step: different moods, seeds and humans, one human lost for a while (its plans fall out of step)."""
    model = make_model("ours", seed=4)
    moods, seeds = ("default", "happy", "sad"), (0, 1, 2)

    def humans(j):
        out = [_pose(2 + np.sin(0.05 * j + i), np.cos(0.03 * j * (i + 1)), 1.7, np.pi + 0.2 * i) for i in range(3)]
        if 30 <= j < 110:
            out[1] = None  # lost past untracked_stand_after: its plan is dropped and restarts later
        return out

    robot = _pose(0, 0, 0.38, 0.0)
    alone = [StreamingPredictor(model, m, RuntimeConfig(replan_every=k, seed=s)) for m, s in zip(moods, seeds)]
    together = [StreamingPredictor(model, m, RuntimeConfig(replan_every=k, seed=s)) for m, s in zip(moods, seeds)]
    batch_sizes = []
    for j in range(160):
        t, hs = j * DT, humans(j)
        expected = [p.step(t, robot, h) for p, h in zip(alone, hs)]
        due = [p for p, h in zip(together, hs) if p.begin(t, robot, h)]
        plans = dict(zip(map(id, due), plan_together(due)))
        if due:
            batch_sizes.append(len(due))
        got = [p.end(plans.get(id(p))) for p in together]
        for e, g in zip(expected, got):
            assert e.mode == g.mode and e.behavior == g.behavior
            assert np.allclose(e.axes, g.axes, atol=1e-4)
    assert max(batch_sizes) == 3 and min(batch_sizes) < 3  # batched, and out of step once one was lost
    assert [p.stats.plans for p in alone] == [p.stats.plans for p in together]


def test_begin_and_end_are_checked():
    model = make_model()
    rt = StreamingPredictor(model, "default")
    with pytest.raises(RuntimeError, match="end called without begin"):
        rt.end(None)
    assert rt.begin(0.0, _pose(0, 0, 0.38, 0), None)
    with pytest.raises(RuntimeError, match="begin called twice"):
        rt.begin(0.0, _pose(0, 0, 0.38, 0), None)
    with pytest.raises(ValueError, match="needs a plan"):
        rt.end(None)
    fresh = StreamingPredictor(model, "default")
    assert fresh.begin(0.0, _pose(0, 0, 0.38, 0), None)
    plan = plan_together([fresh])[0]
    fresh.end(plan)
    assert not fresh.begin(DT, _pose(0, 0, 0.38, 0), None)  # the window's second frame
    with pytest.raises(ValueError, match="needs no plan"):
        fresh.end(plan)
    other = StreamingPredictor(make_model(seed=5), "default")
    assert other.begin(0.0, _pose(0, 0, 0.38, 0), None)
    with pytest.raises(ValueError, match="share one model"):
        plan_together([rt, other])
    with pytest.raises(RuntimeError, match="asynchronous"):
        StreamingPredictor(model, "default", RuntimeConfig(asynchronous=True)).begin(0.0, _pose(0, 0, 0.38, 0), None)


def _even_heads(model, behavior_bias: dict[str, float] | None = None):
    """Classifier heads whose outputs do not depend on the input: equal mode logits, behavior logits from
    ``behavior_bias`` (others far below)."""
    with torch.no_grad():
        model.network.mode_head.weight.zero_()
        model.network.mode_head.bias.zero_()
        model.network.behavior_head.weight.zero_()
        model.network.behavior_head.bias.fill_(-30.0)
        for name, b in (behavior_bias or {"none": 0.0}).items():
            model.network.behavior_head.bias[behavior_id(name)] = b
    return model


def test_sampled_mode_follows_the_heads_probabilities_calibrated_for_the_class_weights():
    # make_model trains with mode weights (1, 2): equal logits are q = (1/2, 1/2), the data's p = (2/3, 1/3)
    model = _even_heads(make_model())
    human = _pose(1.5, 0.0, 1.7, np.pi)
    modes = {}
    for discrete in ("argmax", "sample"):
        p = StreamingPredictor(model, "default", RuntimeConfig(discrete=discrete, seed=3))
        modes[discrete] = [p.step(i * DT, _pose(0, 0, 0.3, 0.0), human).mode for i in range(9000)]
    assert set(modes["argmax"]) == {MODES[0]}
    share = np.mean([m == MODES[0] for m in modes["sample"]])  # 360 plans, each its own draw
    assert abs(share - 2 / 3) < 0.06, share


def test_drawn_events_keep_their_rate_when_plans_come_more_often():
    """A window's probabilities are for N frames; replanning every K < N frames scales each event's
    probability by K / N, so the mode switches per second stay those of K = N (unscaled, K = 5 would switch
    about five times as often) and the share of each mode stays the heads' (2/3 stand)."""
    model = _even_heads(make_model())
    human = _pose(1.5, 0.0, 1.7, np.pi)

    def run(k: int):
        p = StreamingPredictor(model, "default", RuntimeConfig(replan_every=k, discrete="sample", seed=5))
        modes = [p.step(i * DT, _pose(0, 0, 0.3, 0.0), human).mode for i in range(15000)]
        return p.stats.mode_switches, np.mean([m == MODES[0] for m in modes])

    (every_window, share_n), (every_5, share_5) = run(None), run(5)
    assert 0.7 < every_5 / every_window < 1.4, (every_window, every_5)
    assert abs(share_5 - 2 / 3) < 0.08 and abs(share_n - 2 / 3) < 0.08, (share_n, share_5)


def test_sampled_behaviors_fire_where_argmax_never_does_and_repeat_with_the_seed():
    # behavior weights of make_model: linspace(0.5, 2, 16); nod's q 0.3 is below the argmax threshold
    q_nod = 0.3
    model = _even_heads(make_model(), {"none": 0.0, "nod": float(np.log(q_nod / (1 - q_nod)))})
    human = _pose(1.5, 0.0, 1.7, np.pi)

    def fired(discrete: str, seed: int) -> list[float]:
        p = StreamingPredictor(model, "default", RuntimeConfig(discrete=discrete, seed=seed))
        return [f.t for f in (p.step(i * DT, _pose(0, 0, 0.3, 0.0), human) for i in range(3000)) if f.behavior]

    assert fired("argmax", 0) == []
    a = fired("sample", 0)
    assert a and a == fired("sample", 0) and a != fired("sample", 1)
    with pytest.raises(ValueError, match="discrete"):
        RuntimeConfig(discrete="threshold")


def test_a_behavior_the_robot_does_not_play_is_dropped_and_counted():
    # zero-shot on g1 the model pressed 'spin', which g1 does not play: the adapter refuses such a frame
    model = _force_behavior(make_model(), "nod", "stand")
    human = _pose(1.5, 0.0, 1.7, np.pi)
    for playable, fired in ((None, True), (("wave",), False)):
        rt = StreamingPredictor(model, "default", playable=playable)
        frames = [rt.step(i * DT, _pose(0, 0, 0.3, 0.0), human) for i in range(60)]
        assert any(f.behavior == "nod" for f in frames) is fired
        assert rt.stats.behaviors_dropped_for_robot == (0 if fired else rt.stats.plans)


def test_mode_hold_keeps_a_mode_at_least_that_long_and_counts_what_it_held():
    """Drawn modes of a 50/50 mode head flip at many plans; with ``mode_hold`` no switch comes sooner than
    the hold after the last one (the scripted operator's own rule), and the held plans are counted."""
    model = make_model()
    with torch.no_grad():
        model.network.mode_head.weight.zero_()
        model.network.mode_head.bias.zero_()
    human = _pose(1.5, 0.0, 1.7, np.pi)

    def switch_ticks(hold: float, k: int):
        rt = StreamingPredictor(model, "default", RuntimeConfig(discrete="sample", seed=4, replan_every=k,
                                                                mode_hold=hold))
        modes = [rt.step(i * DT, _pose(0, 0, 0.3, 0.0), human).mode for i in range(1500)]
        return [i for i in range(1, len(modes)) if modes[i] != modes[i - 1]], rt.stats

    free, stats = switch_ticks(0.0, 10)
    assert min(np.diff(free)) == 10 and stats.mode_holds == 0  # a flip at the very next plan happens
    held, stats = switch_ticks(1.0, 10)
    assert held and min(np.diff(held)) >= 50 and stats.mode_holds > 0
    assert len(held) < len(free)
    with pytest.raises(ValueError, match="mode_hold"):
        RuntimeConfig(mode_hold=-1.0)
