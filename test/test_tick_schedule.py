"""TickSchedule (pnac_ros.nodes.tick_schedule): a real-time loop's late ticks."""

from pnac_ros.nodes.tick_schedule import TickSchedule
import pytest


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def ticks_at(times, period=0.01, counted=None):
    clock = Clock()
    schedule = TickSchedule(period, clock)
    lateness = []
    for i, t in enumerate(times):
        clock.now = t
        lateness.append(schedule.tick(count=True if counted is None else counted[i]))
    return schedule, lateness


def test_on_time_ticks_are_not_late():
    schedule, lateness = ticks_at([0.0, 0.01, 0.02, 0.0301, 0.0399])
    assert (schedule.ticks, schedule.late, schedule.skipped) == (5, 0, 0)
    assert lateness == pytest.approx([0.0, 0.0, 0.0, 0.0001, 0.0])    # early counts 0
    assert schedule.worst == pytest.approx(0.0001)


def test_a_tick_more_than_half_a_period_late_counts_and_the_schedule_stays():
    # 6.5 ms late at 0.0265, then the timer's next tick is due at 0.03 as before.
    schedule, lateness = ticks_at([0.0, 0.01, 0.0265, 0.03, 0.04])
    assert lateness == pytest.approx([0.0, 0.0, 0.0065, 0.0, 0.0])
    assert (schedule.late, schedule.skipped) == (1, 0)
    assert schedule.worst == pytest.approx(0.0065)


def test_a_late_first_tick_does_not_hide_a_later_late_one():
    # The first tick 3 ms late: the schedule moves to the on-time ticks after it, so the
    # tick due at 0.03 that comes at 0.0365 is 6.5 ms late (3.5 ms against the first tick).
    schedule, lateness = ticks_at([0.003, 0.01, 0.02, 0.0365])
    assert lateness == pytest.approx([0.0, 0.0, 0.0, 0.0065])
    assert schedule.late == 1


def test_a_tick_later_than_a_period_skips_periods_as_the_timer_does():
    # Due at 0.02, comes at 0.045: 25 ms late, two whole periods skipped; next due 0.05.
    schedule, lateness = ticks_at([0.0, 0.01, 0.045, 0.05, 0.06])
    assert lateness == pytest.approx([0.0, 0.0, 0.025, 0.0, 0.0])
    assert (schedule.late, schedule.skipped) == (1, 2)


def test_uncounted_ticks_keep_the_schedule_but_not_the_figures():
    schedule, _ = ticks_at([0.0, 0.018, 0.02, 0.036], counted=[False, False, True, True])
    assert (schedule.ticks, schedule.late) == (2, 1)       # only the last was counted late
    assert schedule.worst == pytest.approx(0.006)


def test_a_restart_follows_a_reset_timer():
    clock = Clock()
    schedule = TickSchedule(0.01, clock)
    for t in (0.0, 0.0185):             # the second tick 8.5 ms late: then the timer reset
        clock.now = t
        schedule.tick()
    schedule.restart()
    lateness = []
    for t in (0.0285, 0.0385, 0.0496):  # due 10 ms after the reset, then every 10 ms
        clock.now = t
        lateness.append(schedule.tick())
    assert lateness == pytest.approx([0.0, 0.0, 0.0011])
    assert (schedule.ticks, schedule.late) == (5, 1)
