"""The bottom layer: errors, YAML loading and atomic file writes, used by every
layer above."""
