"""Transition costs (paper Section 3).

Six difference features per sprite pair (:mod:`.features`), a two-stage linear classifier
(:mod:`.classifier`, trained from labelled pairs, :mod:`.labelling`, or by default from the
footage's own consecutive frames), and the costs of eq. 1, ``C(i->j) = D(i+1,j) + D(i,j-1)``,
kept as a sparse graph (:mod:`.find`).
"""
