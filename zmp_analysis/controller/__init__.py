"""The paper's roll-rate controller: design, closed-loop simulation and bundled scenarios.

- :mod:`~zmp_analysis.controller.parameters`: the plant, the compensator, the PD comparison controller, presets.
- :mod:`~zmp_analysis.controller.design`: transfer functions and the stability analysis (:func:`design_report`).
- :mod:`~zmp_analysis.controller.report`: its result, :class:`DesignReport`, as JSON and as text.
- :mod:`~zmp_analysis.controller.plots`: the design figures.
- :mod:`~zmp_analysis.controller.scenarios`: the scenarios, :class:`SimulationOptions`, the bundled logs' runs.
- :mod:`~zmp_analysis.controller.closed_loop`: the RK4 integrator with Coulomb stick–slip.
- :mod:`~zmp_analysis.controller.simulation`: :func:`simulate_core`, :func:`simulate` (a log), the calibration.
"""
