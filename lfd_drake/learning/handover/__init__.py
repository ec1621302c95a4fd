"""The robot's side of the baggage hand-over (seed 000, Sec. III.B interaction phase).

* :mod:`.blend` -- eq. (6)-(7): the blend weight ``w = exp(-d/D)``, the blended joint
  target ``theta* = phi w + theta (1 - w)``, and ``d_n``, the learned distance between the
  teachers' nearest wrists per HRI state.
* :mod:`.retarget` -- the interaction partner's learned arm angles ``theta`` (human arm
  angles) mapped to Baxter's arm joints by kernel regression over key-pose correspondences.
* :mod:`.sequencer` -- the behaviour sequencer: task order, responses, refusals.

Nothing here imports pydrake.
"""

from lfd_drake.learning.handover.blend import (
    blend,
    blend_weight,
    nearest_wrist_distances,
)
from lfd_drake.learning.handover.retarget import KeyPoseRetarget, baxter_key_pose_retarget
from lfd_drake.learning.handover.sequencer import (
    PHASES,
    TASK,
    Sequencer,
    SequencerInput,
    SequencerOutput,
)

__all__ = ["PHASES", "TASK", "KeyPoseRetarget", "Sequencer", "SequencerInput",
           "SequencerOutput", "baxter_key_pose_retarget", "blend", "blend_weight",
           "nearest_wrist_distances"]
