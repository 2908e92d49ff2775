"""NumPy references for the learners' building blocks (written from the papers' formulas)."""

import numpy as np


def per_probabilities(td_errors, alpha=0.6, eps=1e-6):
    """P(i) = p_i / sum p, p = (|td| + eps)^alpha (Schaul et al. 2016, Eq. 1)."""
    p = (np.abs(np.asarray(td_errors, np.float64)) + eps) ** alpha
    return p / p.sum()


def per_weights(probs_of_sampled, n, beta):
    """w = (N P(i))^-beta, normalised by the batch maximum."""
    w = (n * np.asarray(probs_of_sampled, np.float64)) ** (-beta)
    return w / w.max()


def double_q_target(q_next_online, q_next_target, reward, discount):
    out = []
    for qo, qt, r, d in zip(q_next_online, q_next_target, reward, discount):
        a = int(np.argmax(qo))
        out.append(r + d * qt[a])
    return np.asarray(out)
