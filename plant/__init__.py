"""The EMB brake corner: the full nonlinear model, its parameters, integrator, sensors."""
