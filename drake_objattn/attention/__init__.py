"""Task-specific attention W (paper Sec. 3.2): p(o_i | w_j) = softmax_i(w_j . f(o_i)),
trained from a few demonstrations (HDF5, robomimic layout) with the entropy
term L_ent, then frozen. No pydrake at import time."""
