"""Parameter intervals and the unidentifiable directions, from the LM Jacobian at the optimum.

Linearised least squares: ``cov = s^2 (J^T J)^-1`` with ``J`` the weighted residual Jacobian
(data rows and ridge rows) in the physical parameters and ``s^2 = SSR_data / (m - n)``.  The
path residuals of neighbouring samples are correlated (one movement gives ~170 samples,
not ~170 independent errors), so these intervals are lower bounds on the real uncertainty.

The identifiability is read from the data rows alone, scaled by the bound widths
(``J diag(hi - lo)``): a singular value below ``rel_tol`` of the largest is a direction the
recordings do not pin down; each is named by its largest components.
"""

from __future__ import annotations

import numpy as np

Z_95 = 1.959963984540054
"""Two-sided 95 % normal quantile."""


def intervals(x, jacobian, residual, n_data: int, labels, widths, *, rel_tol: float = 1e-3) -> dict:
    """``{params: [{label, value, std, lo95, hi95}], s2, dof, singular_values (width-scaled, data rows),
    unidentified: [{singular_value_rel, direction: {label: weight}}]}``."""
    x = np.asarray(x, dtype=np.float64)
    j = np.asarray(jacobian, dtype=np.float64)
    r = np.asarray(residual, dtype=np.float64)
    n = x.size
    dof = max(n_data - n, 1)
    s2 = float(r[:n_data] @ r[:n_data]) / dof
    cov = s2 * np.linalg.pinv(j.T @ j)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    rows = [{"label": lab, "value": float(v), "std": float(s), "lo95": float(v - Z_95 * s), "hi95": float(v + Z_95 * s)}
            for lab, v, s in zip(labels, x, std)]
    js = j[:n_data] * np.asarray(widths, dtype=np.float64)[None, :]
    _, sv, vt = np.linalg.svd(js, full_matrices=False)
    rel = sv / sv[0] if sv[0] > 0 else np.zeros_like(sv)
    weak = []
    for i in np.where(rel < rel_tol)[0]:
        comp = vt[i]
        top = np.argsort(-np.abs(comp))[:4]
        weak.append({"singular_value_rel": float(rel[i]),
                     "direction": {labels[k]: round(float(comp[k]), 3) for k in top if abs(comp[k]) > 0.1}})
    return {"params": rows, "s2": s2, "dof": dof, "singular_values_rel": rel.tolist(), "unidentified": weak,
            "rel_tol": rel_tol,
            "note": "linearised s^2 (J^T J)^-1; path samples are correlated, so the intervals are lower bounds"}
