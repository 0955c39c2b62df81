"""The LeafSystems of the paper's Fig. 4 and around it, one family per module.
Imports cdpr_drake.model and cdpr_drake.common only."""
