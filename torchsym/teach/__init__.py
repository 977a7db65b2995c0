"""Teaching: a person answers the learner's questions, in the browser or the terminal.

- :class:`TeachingSession` (:mod:`~torchsym.teach.session`): drives one
  :class:`~torchsym.active.Learner` (over the bank, or the robot) for a person who answers in
  their own time: ``current_question()``, ``answer(id, "yes" | "no" | "skip")``; exact resume.
- The session file (:mod:`~torchsym.teach.records`): one fsynced JSON line per answer
  (:class:`SessionHeader`, :class:`AnswerRecord`, :class:`BuildRecord`), read back by
  :func:`read_session`.
- Questions (:mod:`~torchsym.teach.questions`): the question on screen, readable object names,
  text and pictures.
- Faces: the web page (:mod:`~torchsym.teach.web`, stdlib server, shipped page) and the
  terminal (:mod:`~torchsym.teach.terminal`).
"""

from torchsym.teach.questions import Question, describe_situation, object_labels, render_question
from torchsym.teach.records import (
    AnswerRecord,
    BuildRecord,
    SessionError,
    SessionFile,
    SessionHeader,
    read_session,
)
from torchsym.teach.session import (
    AnswerOutcome,
    StaleQuestionError,
    TeachingConfig,
    TeachingSession,
    open_session,
    prepare,
)

__all__ = [
    "AnswerOutcome",
    "AnswerRecord",
    "BuildRecord",
    "Question",
    "SessionError",
    "SessionFile",
    "SessionHeader",
    "StaleQuestionError",
    "TeachingConfig",
    "TeachingSession",
    "describe_situation",
    "object_labels",
    "open_session",
    "prepare",
    "read_session",
    "render_question",
]
