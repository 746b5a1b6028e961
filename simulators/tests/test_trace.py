import time

from dome_sim.trace import TraceFollower


def test_each_trigger_pulse_reports_the_light_that_fell_during_it(tmp_path):
    path = tmp_path / "trace.txt"
    follower = TraceFollower(str(path))
    got = []
    follower.listen(1, got.append)
    follower.start()
    with open(path, "w") as fh:
        fh.write("# facedome pin trace v1 tick_hz=1000000\n")
        fh.write("1000 LED 5 255\n")
        fh.write("3000 TRIG 0002 1\n")        # line 1 only
        fh.write("3000 TRIG 0001 1\n")        # line 0: nobody listens
        fh.write("5000 PUMP 40\n")            # unknown kinds are ignored
        fh.write("7000 TRIG 0003 0\n")
        fh.write("7000 LED 5 0\n")
        fh.write("9000 LED 6 128\n")
        fh.write("9500 TRIG 0002 1\n")
        fh.write("10500 LED 6 0\n")
        fh.write("11500 TRIG 0002 0\n")
        fh.flush()
    deadline = time.monotonic() + 2
    while len(got) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    follower.stop()
    assert len(got) == 2
    first, second = got
    assert (first.start_tick, first.end_tick) == (3000, 7000)
    assert first.doses == ((5, 4000e-6),)
    # LED 6 at half level overlaps the second pulse for 1000 us
    assert second.doses[0][0] == 6
    assert abs(second.doses[0][1] - 128 / 255 * 1000e-6) < 1e-12
