"""cdpr_drake: cable-driven parallel robots under visual servoing with tension
management (Zake et al., ICRA 2021), simulated with Drake's systems framework."""

__version__ = "0.1.0"
