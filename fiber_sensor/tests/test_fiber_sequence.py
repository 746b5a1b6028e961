"""The measurement sequence: 23 brackets, vacuum settle and loss, darks."""

import numpy as np
import pytest

from fiber_sensor import (
    N_BRACKETS,
    VacuumError,
    VacuumLostError,
    bracket_exposures_s,
    capture_darks,
    measure_site,
    run_brackets,
)


def test_bracket_plan_is_23_at_two_thirds_stop():
    t = bracket_exposures_s()
    assert t.size == N_BRACKETS == 23
    np.testing.assert_allclose(t[1:] / t[:-1], 2.0 ** (2 / 3), rtol=1e-12)
    assert 80 < t.sum() < 90  # the paper's ~88 s sequence (without readout)


def test_full_sequence_lights_source_only_while_capturing(make_head):
    sim, _ = make_head(noiseless=True)
    br = run_brackets(sim.camera, sim.head)
    assert br.frames.shape == (23, 32, 352, 3) and br.frames.dtype == np.uint16
    assert not sim.head.source_is_on and not br.stopped_early
    dark = capture_darks(sim.camera, sim.head, br.exposures_s[:2], n_frames=2)
    assert dark.frames.shape == (2, 32, 352, 3) and not dark.source_on
    assert dark.frames.max() < 70  # black level 64 plus dark current, no spots


def test_vacuum_lost_mid_bracket_aborts_and_names_the_bracket(make_head):
    sim, _ = make_head(noiseless=True)
    sim.head.lose_vacuum_at_capture(7)
    with pytest.raises(VacuumLostError, match="bracket 8 of 23") as err:
        run_brackets(sim.camera, sim.head)
    assert err.value.bracket == 7
    assert not sim.head.source_is_on
    assert sim.state.captures == 8  # nothing captured after the loss


def test_vacuum_that_never_settles_captures_nothing(make_head):
    sim, _ = make_head(noiseless=True)
    sim.head.set_vacuum(0.5)
    with pytest.raises(VacuumError, match="did not settle"):
        run_brackets(sim.camera, sim.head)
    assert sim.state.captures == 0 and not sim.head.source_is_on


def test_failed_site_leaves_no_folder_and_existing_one_is_refused(make_head, tmp_path):
    sim, cal = make_head(noiseless=True)
    sim.head.lose_vacuum_at_capture(3)
    with pytest.raises(VacuumLostError):
        measure_site(sim.camera, sim.head, cal, tmp_path / "fiber" / "cheek", site="cheek")
    assert not (tmp_path / "fiber" / "cheek").exists()
    (tmp_path / "fiber" / "cheek").mkdir()
    sim.head.lose_vacuum_at_capture(None)
    with pytest.raises(FileExistsError):
        measure_site(sim.camera, sim.head, cal, tmp_path / "fiber" / "cheek", site="cheek")
    assert sim.state.captures == 4  # the refusal came before any capture
