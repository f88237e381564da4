"""Meta-attention (paper Sec. 3.1): the task-independent region proposer that
turns an image into object hypotheses o_i with boxes g(o_i), and the
featurizer f(o_i). Torch and numpy only, no pydrake."""
