"""Active learning: one ask/tell learner over a candidate source, labelled by a teacher.

The protocols (:mod:`~torchsym.active.base`): :class:`CandidateSource` (where candidates come
from and what realising the chosen one means) and :class:`Teacher` (who labels), with the
records :class:`Offer`, :class:`Proposal`, :class:`Query` and :class:`Build`.

Implementations:

- :class:`Learner` (:mod:`~torchsym.active.learner`): ``ask() -> Proposal``,
  ``tell(proposal, label) -> Query``, ``skip(proposal)``; one run or a batch of ``R``.
- :class:`QuestionsPerBuild` (:mod:`~torchsym.active.questions`): several questions per built
  scene, the scene chosen by the joint gain of the set it offers.
- :class:`SituationBank` (:mod:`~torchsym.active.bank`): the simulated bank of situations.
- :class:`RobotSource` (:mod:`~torchsym.active.robot`): the robot draws re-arrangements of the
  objects on its table, builds the chosen one and senses it.
- :class:`OracleTeacher`, :class:`NoisyTeacher` (:mod:`~torchsym.active.teachers`).
- :func:`learning_setup` (:mod:`~torchsym.active.setup`): bank, symbol, references and test
  set of ``torchsym learn`` and ``torchsym teach``.
"""

from torchsym.active.bank import SituationBank
from torchsym.active.base import (
    Build,
    CandidateSource,
    Generators,
    Offer,
    Proposal,
    Query,
    Teacher,
)
from torchsym.active.learner import Learner, NoPositiveError, classification_rate, first_positive
from torchsym.active.questions import (
    BuildChoice,
    QuestionsPerBuild,
    SceneQuestions,
    scene_questions,
)
from torchsym.active.robot import ReplayMismatchError, RobotSource, robot_references
from torchsym.active.setup import LearningSetup, learning_setup
from torchsym.active.teachers import NoisyTeacher, OracleTeacher

__all__ = [
    "Build",
    "BuildChoice",
    "CandidateSource",
    "Generators",
    "Learner",
    "LearningSetup",
    "NoPositiveError",
    "NoisyTeacher",
    "Offer",
    "OracleTeacher",
    "Proposal",
    "Query",
    "QuestionsPerBuild",
    "ReplayMismatchError",
    "RobotSource",
    "SceneQuestions",
    "SituationBank",
    "Teacher",
    "classification_rate",
    "first_positive",
    "learning_setup",
    "robot_references",
    "scene_questions",
]
