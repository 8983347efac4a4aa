"""Control costs (paper Section 5) and the total cost of eq. 3.

The motion model (:mod:`.motion`: ``p_{t+1} = p_t + d(f_t)``), the smoothness term of eq. 2 and
the control terms of Sections 5.1-5.4, evaluated for many candidate sequences at once.
"""
