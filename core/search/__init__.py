"""Finding sequences (paper Section 4): beam search (4.1) and repeated subsequence replacement (4.2).

Shortest paths ``F(i)``, ``B(i)`` and ``S*(i -> t)`` (:mod:`.shortest_paths`), the beam baseline
(:mod:`.beam`), starts that walk a path to its end (:mod:`.reach`), the hill climb itself
(:mod:`.replacement`) and the run plan that strings them together (:mod:`.solve`).
"""
