"""Controllers, the Drake diagrams that run them (simulation and HIL), safety supervision."""
