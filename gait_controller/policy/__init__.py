"""Gaits chosen without learning: the bank's rules (:mod:`.gait_policy`), their look-ahead search
(:mod:`.lookahead`) and the exhaustive optimal gait (:mod:`.optimal`).  Imports only :mod:`..core`."""
