"""Training: the learning loop (:mod:`.loop`), the bank builders (:mod:`.bankbuild`,
:mod:`.bankbuild_adapt`) and their C fast paths (:mod:`.fastpath`, :mod:`.fastbank`)."""
