"""Parts that add systems into a DiagramBuilder, and the diagrams made of them
(the closed loop of Fig. 4, tracking, the plant demo)."""
