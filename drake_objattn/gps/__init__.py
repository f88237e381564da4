"""Policy learning by guided policy search (paper Sec. 3.3): time-varying
linear-Gaussian local controllers p_i, the KL-constrained LQR C-step, the
global 4x80 policy and its supervised S-step (MDGPS). numpy and torch, no pydrake."""
