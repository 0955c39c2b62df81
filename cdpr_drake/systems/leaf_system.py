"""DiscreteLeafSystem: the base of every block without continuous state.

Why it exists (speed). A Diagram's time derivative calls
CalcTimeDerivatives on every subsystem, and for a Python LeafSystem that
does not define DoCalcTimeDerivatives pydrake's trampoline looks for the
Python override and falls back to C++ on each call, which costs several
times an empty method defined in Python. Over the discrete or stateless
Python blocks of Fig. 4 that was more of every derivative evaluation of the
closed loop than the plant itself (`cdpr-drake bench`).
"""

from pydrake.systems.framework import LeafSystem


class DiscreteLeafSystem(LeafSystem):
    """A LeafSystem with no continuous state (discrete, or stateless): its
    time derivative is empty, said in Python so that the Simulator does not
    pay pydrake's override lookup at every derivative evaluation."""

    def DoCalcTimeDerivatives(self, context, derivatives):
        pass  # no continuous state
