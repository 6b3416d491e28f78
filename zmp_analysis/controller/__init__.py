"""The paper's roll-rate controller: design, closed-loop simulation and bundled scenarios."""
