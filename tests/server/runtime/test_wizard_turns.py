"""The validation walk's turning steps (server/runtime/wizard.py): each round's are + - - + ..., so the
robot's heading swings one step to either side of the heading it was placed at, whatever the
rounds before it walked."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from control.tactile import StepScheduler
from server.config.settings import Settings
from server.runtime.commands import CommandQueue
from server.runtime.wizard import WizardLink


class Host:
    """The part of the runtime WizardLink.command reads: a gait between cycles, a vision that
    asks for no turn, the §4.2.3 step scheduler."""

    def __init__(self) -> None:
        self.settings = Settings()
        self.commands = CommandQueue()
        self.gait = SimpleNamespace(phase=None, cycle_index=0, resume=lambda: None)
        self.window = SimpleNamespace(clear=lambda: None)
        self.first_cycle = 0
        self.classify_next = True
        self.steer = (0.0, 0.0)
        self.scheduler = StepScheduler(self.settings.tactile.turn_threshold_rad_s)
        self.turns: list[float] = []  # the turn of every cycle commanded

    def visual_command(self) -> tuple[float, float]:
        return 0.04, 0.0

    def command_cycle(self, speed: float, turn: float) -> None:
        cmd = self.scheduler.next(turn)
        self.classify_next = cmd.classify
        self.steer = (speed, cmd.turn_rad_s)
        self.turns.append(cmd.turn_rad_s)
        self.gait.cycle_index += 1


def session() -> Any:
    return SimpleNamespace(
        walking=True,
        plan=SimpleNamespace(drive="semi-autonomous"),
        wizard=SimpleNamespace(validating=True),
        placed=lambda: None,
        view=dict,
    )


def round_turns(link: WizardLink, host: Host, cycles: int) -> list[float]:
    link.action("placed")
    host.commands.apply_all()  # the gait loop takes the placement in
    host.turns.clear()
    for _ in range(cycles):
        link.command(0.0)
    return [t for t in host.turns if t != 0.0]


def test_every_round_of_the_validation_walk_swings_about_its_placed_heading() -> None:
    host = Host()
    link = WizardLink(host)  # type: ignore[arg-type]
    link.session = session()
    amp = host.settings.learning.validation_turn_rad_s
    assert amp > host.settings.tactile.turn_threshold_rad_s  # a turning step, not a turned classified one
    first = round_turns(link, host, 5)  # 3 turning steps: the next round would start mid-pattern
    assert first == [amp, -amp, -amp]
    for _ in range(2):
        turns = round_turns(link, host, 8)
        assert turns == [amp, -amp, -amp, amp]
        heading = [sum(turns[: i + 1]) / amp for i in range(len(turns))]  # in steps
        assert max(abs(h) for h in heading) <= 1 + 1e-9, heading
