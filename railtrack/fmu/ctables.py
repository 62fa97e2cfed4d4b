"""The fit tables of the native C models: the real modal realisation of the stored fits
(:func:`modal_blocks`) and the generated header ``railtrack_fits.h`` (:func:`fit_header`,
17 significant digits, so the C doubles are the JSON doubles), shared by the track FMUs
(:mod:`railtrack.fmu.native`) and the bay FMUs (:mod:`railtrack.fmu.bay`)."""
from dataclasses import dataclass

import numpy as np

from ..errors import RailtrackError

__all__ = ["Block", "modal_blocks", "fit_header", "pad_sets", "state_counts", "served_range",
           "n_ports", "FILTER_MAX"]

FILTER_MAX = 20.0  # Hz: the max of load_filter_frequency


def n_ports(docs):
    """Number of ports (wheels) of the fit documents (all alike)."""
    counts = {np.asarray(d["B"], dtype=float).reshape(len(d["A"]), -1).shape[1] for d in docs}
    if len(counts) != 1:
        raise RailtrackError("fits with different numbers of wheels in one native FMU")
    return counts.pop()


@dataclass(frozen=True)
class Block:
    """One block of a real modal realisation: ``index`` of its first state; ``two`` for a
    2×2 block ``[[a, b], [-b, a]]`` (poles ``a ∓ i b``, 1/s); ``B1, B2`` (1), ``C1, C2`` (m/(N s)),
    each an array over the ports (N,)."""
    index: int
    two: bool
    a: float
    b: float
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray


def modal_blocks(doc):
    """Blocks of a fit document's ``A`` (real modal form); :class:`RailtrackError` otherwise.

    The native FMUs step each block in closed form, so ``A`` must be block diagonal with
    1×1 blocks and 2×2 blocks ``[[a, b], [-b, a]]``, and ``D`` must be 0.
    """
    A = np.asarray(doc["A"], dtype=float)
    n = A.shape[0]
    B = np.asarray(doc["B"], dtype=float).reshape(n, -1)  # (n, N): one column per port
    C = np.asarray(doc["C"], dtype=float).reshape(B.shape[1], -1).T  # (n, N)
    if A.shape != (n, n) or C.shape != B.shape:
        raise RailtrackError(f"fit of pad {doc.get('pad')!r}: A, B, C shapes do not match")
    # a MIMO fit keeps the states of one pole pair N apart: bring coupled states together
    # (a permutation of the states; the transfer matrix is unchanged)
    order, seen = [], set()
    for i in range(n):
        if i not in seen:
            mates = [j for j in np.nonzero((A[i] != 0) | (A[:, i] != 0))[0] if j != i]
            group = [i] + [j for j in mates if j not in seen][:1]
            order += group
            seen.update(group)
    A, B, C = A[np.ix_(order, order)], B[order], C[order]
    if False:
        raise RailtrackError(f"fit of pad {doc.get('pad')!r}: A, B, C shapes do not match")
    if np.any(np.asarray(doc.get("D", 0.0), dtype=float) != 0.0):
        raise RailtrackError(f"fit of pad {doc.get('pad')!r}: D must be 0 for the native FMU")
    blocks, i, mask = [], 0, np.zeros_like(A, dtype=bool)
    while i < n:
        if i + 1 < n and A[i, i + 1] != 0.0:
            a, b = A[i, i], A[i, i + 1]
            if A[i + 1, i] != -b or A[i + 1, i + 1] != a:
                raise RailtrackError(f"fit of pad {doc.get('pad')!r}: A is not in real modal "
                                     f"form at rows {i}, {i + 1}")
            blocks.append(Block(i, True, a, b, B[i], B[i + 1], C[i], C[i + 1]))
            mask[i:i + 2, i:i + 2] = True
            i += 2
        else:
            z = np.zeros(B.shape[1])
            blocks.append(Block(i, False, A[i, i], 0.0, B[i], z, C[i], z))
            mask[i, i] = True
            i += 1
    if np.any(A[~mask] != 0.0):
        raise RailtrackError(f"fit of pad {doc.get('pad')!r}: A is not block diagonal")
    if any(blk.a >= 0.0 for blk in blocks):
        raise RailtrackError(f"fit of pad {doc.get('pad')!r}: a pole is not stable")
    return blocks


def _c(x):
    """A C double literal that round-trips exactly."""
    text = repr(float(x))
    if not np.isfinite(x):
        raise RailtrackError(f"non-finite number {x!r} in a fit")
    return text if any(ch in text for ch in ".en") else text + ".0"


def _arr(values):
    """A C initialiser ``{x1, x2, ...}`` of doubles that round-trip exactly."""
    return "{" + ", ".join(_c(v) for v in np.atleast_1d(values)) + "}"


def _cstr(s):
    return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"') + '"'


def pad_sets(docs, load_fits=None):
    """The fits per pad the native FMU serves: a list of ``{pad, nominal, load_min, load_max,
    origins, fits}`` (``fits``: fit-document-like dicts, one per grid load, increasing).

    ``load_fits``: the load-fits documents (``models/load_fits``,
    :mod:`railtrack.statespace.loadfits`; several wheels: the one bogie document of
    :mod:`railtrack.statespace.bogieloadfits`, every wheel at the common load): every grid
    load, served on ``[load_min, load_max]`` by the blend of neighbours. Without them every
    document of ``docs`` is a pad served at its ``static_load`` only.
    """
    if not load_fits:
        return [{"pad": d["pad"], "nominal": float(d["static_load"]),
                 "load_min": float(d["static_load"]), "load_max": float(d["static_load"]),
                 "origins": [], "fits": [d]} for d in docs]
    sets = []
    for lf in load_fits:
        fits = [{"pad": lf["pad"], "damping": lf["damping"], "band": lf["band"],
                 "static_load": g["load"], "A": g["A"], "B": g["B"], "C": g["C"],
                 "D": g.get("D", 0.0), "order": g["order"],
                 "static_deflection": g["static_deflection"],
                 "static_compliance": g["static_compliance"],
                 **({"positions": lf["positions"]} if "positions" in lf else {}),
                 "parameter_digest": lf.get("parameter_digest", "")} for g in lf["grid"]]
        sets.append({"pad": lf["pad"], "nominal": float(lf["static_load"]),
                     "load_min": float(lf["load_min"]), "load_max": float(lf["load_max"]),
                     "origins": [float(o) for o in lf["origins"]], "fits": fits})
    return sets


def state_counts(sets):
    """``(nx, nx_all)``: model-exchange states (the largest blend of two neighbours) and the
    largest sum of a pad's grid orders (the scheduled co-simulation steps them all)."""
    nx, nx_all = 0, 0
    for s in sets:
        orders = [int(d["order"]) for d in s["fits"]]
        pairs = [a + b for a, b in zip(orders, orders[1:])] or orders
        nx, nx_all = max(nx, *pairs), max(nx_all, sum(orders))
    return nx, nx_all


def me_states(sets, n_ports, scheduled=False):
    """``(nx, nxf)``: model-exchange states and, of them, the load filter's (``Fm``,
    ``Fm'``). ``scheduled`` (one wheel; ``build-fmu --model-exchange-load-filter``): every
    grid fit's states (the load-scheduled model runs them all; the fixed-load model the
    blend's, the rest stay 0) and the filter's two; else the blend's (as before)."""
    nx, nx_all = state_counts(sets)
    return (nx_all + 2, 2) if n_ports == 1 and scheduled else (nx, 0)


def legacy_states(docs, sets):
    """Model-exchange states whose value references are those of the FMU built without load
    grids (a multi-port FMU: its fixed fit's order; one wheel: all). The states beyond them
    and their derivatives follow the legacy derivatives (added, never renumbered)."""
    nx = state_counts(sets)[0]
    if n_ports(docs) > 1 and len(sets[0]["fits"]) > 1:
        return min(nx, int(docs[0]["order"]))
    return nx


def state_value_references(vr_state0, nx, nx0):
    """``(state_vrs, der_vrs)`` of the ``nx`` modal states: the first ``nx0`` states, their
    derivatives, then the remaining states, their derivatives."""
    st = [vr_state0 + i if i < nx0 else vr_state0 + nx0 + i for i in range(nx)]
    der = [vr_state0 + nx0 + i if i < nx0 else vr_state0 + nx + i for i in range(nx)]
    return st, der


def served_range(sets):
    """``(min, max)`` of ``static_load`` (N) that every pad serves: the largest ``load_min``
    and the smallest ``load_max`` of ``sets`` (:func:`pad_sets`, or load-fits documents)."""
    return (max(float(s["load_min"]) for s in sets),
            min(float(s["load_max"]) for s in sets))


def fit_header(docs, guid2, guid3, load_fits=None, me_scheduled=False):
    """Text of ``railtrack_fits.h`` for the fit documents ``docs`` (or, one wheel, the
    load-fits documents ``load_fits``: every grid load of every pad, :func:`pad_sets`);
    ``guid2``/``guid3`` are the tokens the binaries check at instantiation;
    ``me_scheduled``: the model-exchange states of :func:`me_states`."""
    sets = pad_sets(docs, load_fits)
    flat = [d for s in sets for d in s["fits"]]
    if not flat:
        raise RailtrackError("no fits to build the native FMU from")
    blocks = [modal_blocks(d) for d in flat]
    N = n_ports(flat)
    nx, nx_all = state_counts(sets)
    nb = max(len(b) for b in blocks)
    nb_all, k = 0, 0
    for s in sets:
        nb_all = max(nb_all, sum(len(b) for b in blocks[k:k + len(s["fits"])]))
        k += len(s["fits"])
    max_grid = max(len(s["fits"]) for s in sets)
    pads = [s["pad"] for s in sets]
    default = next((i for i, s in enumerate(sets) if s["pad"] == "medium"), 0)
    lo, hi = served_range(sets)
    lines = [
        "/* Generated by railtrack.fmu.ctables.fit_header from models/load_fits (one wheel) or "
        "models/fits: do not edit. */",
        "#ifndef RAILTRACK_FITS_H", "#define RAILTRACK_FITS_H", "",
        f"#define RT_NP {N}", f"#define RT_PORT_VRS {8 * N - 6 if N > 1 else 0}",
        f"#define RT_NX {me_states(sets, N, me_scheduled)[0]}",
        f"#define RT_NXF {me_states(sets, N, me_scheduled)[1]}",
        f"#define RT_NX0 {legacy_states(docs, sets)}",
        f"#define RT_NX_ALL {max(nx, nx_all)}",
        f"#define RT_MAX_BLOCKS {nb}", f"#define RT_NB_ALL {max(nb_all, 2 * nb)}",
        f"#define RT_MAX_GRID {max_grid}", f"#define RT_N_FITS {len(flat)}",
        f"#define RT_N_PADS {len(sets)}",
        f"#define RT_DEFAULT_PAD {default}", f"#define RT_PAD_NAMES {_cstr(', '.join(pads))}",
        f"#define RT_STATIC_LOAD_MIN {_c(lo)}", f"#define RT_STATIC_LOAD_MAX {_c(hi)}",
        f"#define RT_FILTER_MAX {_c(FILTER_MAX)}",
        f"#define RT_GUID_FMI2 {_cstr(guid2)}", f"#define RT_GUID_FMI3 {_cstr(guid3)}", "",
        "typedef struct {",
        "    int index, two;",
        "    double a, b, B1[RT_NP], B2[RT_NP], C1[RT_NP], C2[RT_NP];",
        "} rt_block;",
        "/* one grid load of a pad: static_compliance = dw0/dF there (m/N), origin = o_j of the",
        " * blend coordinate of the interval to the next grid load (0 for the last) */",
        "typedef struct {",
        "    const char *pad, *damping;",
        "    double static_load, static_deflection[RT_NP], static_compliance[RT_NP], origin,",
        "        position[RT_NP], band_low, band_high;",
        "    int order, n_blocks;",
        "    rt_block blocks[RT_MAX_BLOCKS];",
        "} rt_fit;",
        "/* a pad: its grid fits RT_FITS[first .. first + count - 1], increasing load; served on",
        " * [load_min, load_max]; nominal = the parameter set's load (the start value) */",
        "typedef struct {",
        "    const char *pad;",
        "    int first, count;",
        "    double load_min, load_max, nominal;",
        "} rt_pad;", "",
        "/* the tables: defined once, in the model file that defines RT_FITS_DATA; the model's",
        " * other files read them through these declarations (one copy in the binary) */",
        "extern const rt_pad RT_PADS[RT_N_PADS];", "extern const rt_fit RT_FITS[RT_N_FITS];",
        "#ifdef RT_FITS_DATA",
        "const rt_pad RT_PADS[RT_N_PADS] = {"]
    k = 0
    for s in sets:
        lines.append(f"    {{{_cstr(s['pad'])}, {k}, {len(s['fits'])}, {_c(s['load_min'])}, "
                     f"{_c(s['load_max'])}, {_c(s['nominal'])}}},")
        k += len(s["fits"])
    lines += ["};", "const rt_fit RT_FITS[RT_N_FITS] = {"]
    k = 0
    for s in sets:
        origins = list(s["origins"]) + [0.0]
        for i, d in enumerate(s["fits"]):
            bl = blocks[k]
            k += 1
            lines.append(f"    /* pad {d['pad']}, static load {d['static_load']} N, parameter "
                         f"set {str(d.get('parameter_digest', ''))[:16]} */")
            w0 = np.broadcast_to(np.asarray(d["static_deflection"], dtype=float), (N,))
            pos = np.asarray(d.get("positions", [0.0] * N), dtype=float)
            lines.append(f"    {{{_cstr(d['pad'])}, {_cstr(d['damping'])}, "
                         f"{_c(d['static_load'])}, {_arr(w0)}, "
                         f"{_arr(np.broadcast_to(d.get('static_compliance', 0.0), (N,)))}, "
                         f"{_c(origins[i])}, "
                         f"{_arr(pos)}, {_c(d['band'][0])}, {_c(d['band'][1])}, "
                         f"{int(d['order'])}, {len(bl)}, {{")
            for b in bl:
                lines.append(f"        {{{b.index}, {int(b.two)}, {_c(b.a)}, {_c(b.b)}, "
                             f"{_arr(b.B1)}, {_arr(b.B2)}, {_arr(b.C1)}, {_arr(b.C2)}}},")
            lines.append("    }},")
    lines += ["};", "#endif", "", "#endif", ""]
    return "\n".join(lines)
