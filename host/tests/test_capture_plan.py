import pytest

from dome_host.errors import UsageError
from dome_host.session.plan import CapturePlan


def plan(**kw):
    base = dict(leds=(3, 1, 7), exposures_us=(4000, 16000), trigger_lines={"a": 0, "b": 2})
    base.update(kw)
    return CapturePlan(**base)


def test_two_pass_repeats_the_whole_led_sequence_per_exposure():
    m = plan().meanings()
    assert [(s.led, s.exposure_us) for s in m] == [
        (3, 4000), (1, 4000), (7, 4000), (3, 16000), (1, 16000), (7, 16000)]
    assert [s.index for s in m] == list(range(6))


def test_interleaved_puts_both_exposures_of_an_led_back_to_back():
    m = plan(order="interleaved").meanings()
    assert [(s.led, s.exposure_index) for s in m] == [(3, 0), (3, 1), (1, 0), (1, 1), (7, 0), (7, 1)]


def test_controller_steps_fire_every_camera_line():
    steps = plan().controller_steps()
    assert all(s.trigger_mask == 0b101 for s in steps)
    assert [s.exposure_us for s in steps] == [4000] * 3 + [16000] * 3


@pytest.mark.parametrize("kw, words", [
    (dict(leds=()), "no LED"),
    (dict(leds=(1, 1)), "twice"),
    (dict(leds=(150,)), "0 to 149"),
    (dict(exposures_us=(0,)), "positive"),
    (dict(trigger_lines={}), "no camera"),
    (dict(trigger_lines={"a": 1, "b": 1}), "own trigger line"),
    (dict(order="random"), "HDR order"),
    (dict(exposures_us=(90_000,)), "frame period"),
])
def test_bad_plans_say_what_is_wrong(kw, words):
    with pytest.raises(UsageError, match=words):
        plan(**kw).validate()


def test_a_software_triggered_plan_keeps_each_led_lit_for_exposure_plus_budget():
    from dome_host.mcu.plan import PlanLimits, validate_plan
    from dome_host.session.resume import plan_from_manifest

    plan = CapturePlan(leds=(0, 1), exposures_us=(4_000, 24_000), trigger_lines={"a": 0, "b": 1},
                       trigger_latency_us=50_000)
    steps = plan.controller_steps()
    assert [s.exposure_us for s in steps] == [54_000, 54_000, 74_000, 74_000]
    assert [m.exposure_us for m in plan.meanings()] == [4_000, 4_000, 24_000, 24_000]   # the cameras'
    validate_plan(steps, PlanLimits())          # 2 + 24 + 50 + 1 gap = 77 ms fits the 83.3 ms period
    assert plan_from_manifest({"plan": plan.to_json()}) == plan
    with pytest.raises(UsageError, match=r"trigger latency budget 60000 \(86000 us\) does not fit") as err:
        CapturePlan(leds=(0,), exposures_us=(24_000,), trigger_lines={"a": 0}, trigger_latency_us=60_000).validate()
    assert "frame period of at least 87000 us" in err.value.hint


def test_a_no_led_step_is_a_dark_step_that_still_triggers_every_camera():
    from dome_host.protocol.states import NO_LED

    plan = CapturePlan(leds=(NO_LED,), exposures_us=(200, 200), trigger_lines={"a": 0, "b": 3},
                       trigger_latency_us=1_000)
    plan.validate()
    steps = plan.controller_steps()
    assert [s.is_dark for s in steps] == [True, True]
    assert all(s.level == 0 and s.trigger_mask == 0b1001 and s.exposure_us == 1_200 for s in steps)


def test_motion_probes_repeat_the_probe_led_at_the_longest_exposure_through_the_sequence():
    m = plan(probe_every=4, probe_led=1).meanings()
    probes = [s.index for s in m if s.probe]
    # before main steps 0 and 4 (of 6), and after the last: the first, the middle, the end
    assert probes == [0, 5, 8]
    assert all(m[i].led == 1 and m[i].exposure_us == 16000 for i in probes)
    assert [(s.led, s.exposure_us) for s in m if not s.probe] == [(s.led, s.exposure_us) for s in plan().meanings()]
    assert [s.index for s in m] == list(range(9))


def test_a_probe_led_the_plan_does_not_light_is_refused():
    with pytest.raises(UsageError, match="probe LED"):
        plan(probe_every=4, probe_led=9).validate()
