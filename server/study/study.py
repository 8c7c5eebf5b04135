"""A checked study, ready to run: its conditions, scenes, practice and design.

Built only by ``server.study.studyfile`` (``load_study`` / ``parse_study``) after every check
passed, so code holding a ``Study`` can rely on it: each condition has a mode and concrete
controller settings, each scene is loaded, the design is balanced.
"""

from __future__ import annotations

from dataclasses import dataclass

from server.deliberation.config import PromptPolicy
from server.deliberation.decisions import Mode, PromptKind
from server.deliberation.exploration import ExplorationWeights
from server.study.design import Design
from server.study.spec import StudySpec
from sim import Scene

__all__ = ["Condition", "Practice", "Study", "StudyScene"]


@dataclass(frozen=True, slots=True)
class Condition:
    """One condition as the runtime will set it up: ``mode``, the trial's time limit, the
    exploration weights, and the prompt policy (``ask``: the prompt kinds put to the
    operator; ``dismiss_below`` / ``tag_above``: the uncertain band of ``p``; ``stuck_after``
    slips that count as stuck; ``autonomous_tag_p`` when victims are not asked about)."""

    name: str
    mode: Mode
    time_limit_s: float
    weights: ExplorationWeights
    ask: frozenset[PromptKind]
    dismiss_below: float
    tag_above: float
    stuck_after: int
    autonomous_tag_p: float
    description: str = ""

    def prompt_policy(self) -> PromptPolicy:
        """This condition's prompt policy (the runtime's ``prompt_policy`` for its trials)."""
        return PromptPolicy(
            ask=self.ask,
            dismiss_below=self.dismiss_below,
            tag_above=self.tag_above,
            stuck_after=self.stuck_after,
            autonomous_tag_p=self.autonomous_tag_p,
        )


@dataclass(frozen=True, eq=False)
class StudyScene:
    """A scene of the study: ``name`` (the scene file's own ``# scene:``), ``source`` (as the
    study file wrote it), the start index, and the loaded ``scene``."""

    name: str
    source: str
    start: int
    scene: Scene


@dataclass(frozen=True, slots=True)
class Practice:
    """The practice trial: its scene, condition and time limit (not analysed)."""

    scene: StudyScene
    condition: Condition
    time_limit_s: float


@dataclass(frozen=True, eq=False)
class Study:
    """A checked study file: the ``spec`` as written, where it came from (``source``), the
    file's ``sha256``, the resolved conditions and scenes, the practice trial, the design,
    and the warnings found while checking it."""

    spec: StudySpec
    source: str
    sha256: str
    conditions: tuple[Condition, ...]
    scenes: tuple[StudyScene, ...]
    practice: Practice | None
    design: Design
    warnings: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The study's name."""
        return self.spec.name

    @property
    def seed(self) -> int:
        """The seed every assignment and victim layout derives from."""
        return self.spec.seed

    @property
    def participants(self) -> int:
        """The planned number of participants."""
        return self.spec.participants

    def condition(self, name: str) -> Condition:
        """The condition called ``name``; ``KeyError`` listing the study's conditions."""
        for condition in self.conditions:
            if condition.name == name:
                return condition
        known = ", ".join(c.name for c in self.conditions)
        raise KeyError(f"study {self.name!r} has no condition {name!r}; it has {known}")

    def scene(self, name: str) -> StudyScene:
        """The study scene called ``name``; ``KeyError`` listing the study's scenes."""
        for scene in self.scenes:
            if scene.name == name:
                return scene
        if self.practice is not None and self.practice.scene.name == name:
            return self.practice.scene
        known = ", ".join(s.name for s in self.scenes)
        raise KeyError(f"study {self.name!r} has no scene {name!r}; it has {known}")
