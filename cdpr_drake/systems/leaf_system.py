"""DiscreteLeafSystem: the base of every block without continuous state.

Why it exists (speed). A Diagram's time derivative calls
CalcTimeDerivatives on every subsystem, and for a Python LeafSystem that
does not define DoCalcTimeDerivatives pydrake's trampoline looks for the
Python override and falls back to C++ on each call: about 7 µs per block
per derivative evaluation, measured here with Drake 1.58, against about
0.6 µs when the method is defined in Python and does nothing. With nine
discrete or stateless Python blocks in Fig. 4 that was about 65 µs of every
derivative evaluation of the closed loop, more than the plant itself.
"""

from pydrake.systems.framework import LeafSystem


class DiscreteLeafSystem(LeafSystem):
    """A LeafSystem with no continuous state (discrete, or stateless): its
    time derivative is empty, said in Python so that the Simulator does not
    pay pydrake's override lookup at every derivative evaluation."""

    def DoCalcTimeDerivatives(self, context, derivatives):
        pass  # no continuous state
