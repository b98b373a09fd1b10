#!/usr/bin/env python3
"""Derives the closed-form rigid-body dynamics of the three-joint PUMA 560 and writes them as Rust.

    python3 tools/derive_dynamics.py            # writes plant/src/closed_form.rs
    python3 tools/derive_dynamics.py --check    # fails if the checked-in file differs

Needs sympy 1.14.0 (`pip install sympy==1.14.0`); CI runs `--check`.

The derivation is Lagrange's, independent of the Newton-Euler recursion in `dynamics.rs`, so
the test that the two agree to 1e-12 checks both:

    M(q)   = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i
    h_i    = sum_jk Gamma_ijk qd_j qd_k,  Gamma_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2
    g_i    = dP/dq_i,  P = g0 sum_i m_i z_ci        (gravity g0 along -z)

The structure is fixed and read from `params/puma560_params.json`: standard DH, the twists
alpha_i (multiples of 90 degrees, exact), no joint offsets, gravity along -z. The lengths and
mass properties stay symbols. Each entry is reduced to a polynomial in c_i = cos q_i and
s_i = sin q_i with s_i of degree at most one (s^2 = 1 - c^2), a canonical form, and its
coefficients, which depend on the parameters only, become the constants `k[n]`, computed once
when the model is built. A call then evaluates the trigonometric monomials and the common
subexpressions, nothing else.
"""

import argparse
import json
import pathlib
import sys

import sympy as sp

ROOT = pathlib.Path(__file__).resolve().parent.parent
PARAMS = ROOT / "params" / "puma560_params.json"
OUTPUT = ROOT / "plant" / "src" / "dynamics" / "closed_form.rs"
SYMPY_VERSION = "1.14.0"
JOINTS = 3


def exact_twist(alpha):
    """alpha (rad, a float from the file) as an exact multiple of pi/2, or an error."""
    quarter = round(alpha / (sp.pi.evalf() / 2))
    if abs(alpha - quarter * float(sp.pi) / 2) > 1e-12:
        sys.exit(f"{PARAMS.name}: alpha {alpha} is not a multiple of 90 degrees; the closed form assumes it")
    return sp.Rational(quarter, 2) * sp.pi


def structure():
    params = json.loads(PARAMS.read_text())
    links = params["links"][:JOINTS]
    for j, link in enumerate(links):
        if link.get("offset_rad", 0.0) != 0.0:
            sys.exit(f"{PARAMS.name}: joint {j + 1} has an offset; the closed form assumes none")
    gravity = params["gravity_m_s2"]
    if gravity[0] != 0.0 or gravity[1] != 0.0 or gravity[2] >= 0.0:
        sys.exit(f"{PARAMS.name}: gravity {gravity} is not along -z; the closed form assumes it")
    return [exact_twist(link["alpha_rad"]) for link in links]


def symbols():
    """The parameter symbols and how Rust reads each from `ClosedFormInputs` (`p`)."""
    rust = {}

    def sym(name, path):
        s = sp.Symbol(name, real=True)
        rust[s] = path
        return s

    a = [sym(f"a{i}", f"p.a[{i}]") for i in range(JOINTS)]
    d = [sym(f"d{i}", f"p.d[{i}]") for i in range(JOINTS)]
    m = [sym(f"m{i}", f"p.mass[{i}]") for i in range(JOINTS)]
    r = [sp.Matrix([sym(f"r{i}{x}", f"p.com[{i}][{k}]") for k, x in enumerate("xyz")]) for i in range(JOINTS)]
    inertia = []
    for i in range(JOINTS):
        e = {}
        for u in range(3):
            for v in range(u, 3):
                e[(u, v)] = e[(v, u)] = sym(f"I{i}{'xyz'[u]}{'xyz'[v]}", f"p.inertia[{i}][{u}][{v}]")
        inertia.append(sp.Matrix(3, 3, lambda u, v: e[(u, v)]))
    g0 = sym("g0", "p.gravity")
    return a, d, m, r, inertia, g0, rust


def dh(theta, d, a, alpha):
    ct, st, ca, sa = sp.cos(theta), sp.sin(theta), sp.cos(alpha), sp.sin(alpha)
    return sp.Matrix([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="fail if the checked-in file is not current")
    args = parser.parse_args()
    if sp.__version__ != SYMPY_VERSION:
        sys.exit(f"sympy {sp.__version__} found; this script is pinned to {SYMPY_VERSION} (pip install sympy=={SYMPY_VERSION})")

    alphas = structure()
    a, d, m, r, inertia, g0, rust = symbols()
    q = sp.symbols("q0:3", real=True)
    c = sp.symbols("c0:3", real=True)
    s = sp.symbols("s0:3", real=True)
    qd = sp.symbols("qd0:3", real=True)

    # Kinematics of every link's centre of mass and frame.
    transform = sp.eye(4)
    frames, centres = [], []
    for i in range(JOINTS):
        transform = transform * dh(q[i], d[i], a[i], alphas[i])
        frames.append(transform)
        centres.append((transform * sp.Matrix([*r[i], 1]))[:3, 0])
    axes = [sp.Matrix([0, 0, 1])] + [frames[i][:3, 2] for i in range(JOINTS - 1)]

    mass = sp.zeros(JOINTS, JOINTS)
    potential = 0
    for i in range(JOINTS):
        jv = centres[i].jacobian(sp.Matrix(q))
        jw = sp.zeros(3, JOINTS)
        for j in range(i + 1):
            jw[:, j] = axes[j]
        rot = frames[i][:3, :3]
        mass += m[i] * jv.T * jv + jw.T * rot * inertia[i] * rot.T * jw
        potential += g0 * m[i] * centres[i][2]

    trig = {sp.cos(q[i]): c[i] for i in range(JOINTS)} | {sp.sin(q[i]): s[i] for i in range(JOINTS)}
    gens = [*c, *s]

    def canonical(expr):
        """The polynomial in c, s with every s of degree <= 1."""
        poly = sp.Poly(sp.expand(expr.subs(trig)), *gens)
        out = 0
        for powers, coeff in poly.terms():
            term = coeff
            for i in range(JOINTS):
                term *= c[i] ** powers[i] * s[i] ** (powers[JOINTS + i] % 2)
                term *= (1 - c[i] ** 2) ** (powers[JOINTS + i] // 2)
            out += term
        return sp.expand(out)

    def dq(expr, i):
        return canonical(sp.diff(expr, c[i]) * -s[i] + sp.diff(expr, s[i]) * c[i])

    m_poly = [[canonical(mass[i, j]) for j in range(JOINTS)] for i in range(JOINTS)]
    g_poly = [canonical(sp.diff(potential, q[i])) for i in range(JOINTS)]
    dm = [[[dq(m_poly[i][j], k) for k in range(JOINTS)] for j in range(JOINTS)] for i in range(JOINTS)]
    h_poly = []
    for i in range(JOINTS):
        h = 0
        for j in range(JOINTS):
            for k in range(JOINTS):
                gamma = (dm[i][j][k] + dm[i][k][j] - dm[j][k][i]) / 2
                h += gamma * qd[j] * qd[k]
        h_poly.append(canonical(h))

    # The parameter coefficients of every monomial, each named once (up to a rational factor).
    constants, names = [], {}

    def constant(expr):
        coeff, prim = sp.Poly(expr, *rust).primitive()
        if prim.LC() < 0:
            coeff, prim = -coeff, -prim
        key = prim.as_expr()
        if key not in names:
            names[key] = sp.Symbol(f"k{len(constants)}")
            constants.append(key)
        return coeff * names[key]

    def split(expr, variables):
        out = sp.Integer(0)
        for powers, coeff in sp.Poly(expr, *variables).terms():
            if coeff == 0:
                continue
            monomial = sp.Mul(*[v**p for v, p in zip(variables, powers)])
            out += constant(coeff) * monomial
        return out

    # Fourier form: every entry as a sum of cos and sin of integer combinations of the joint
    # angles, with constant (and, for h, qd-quadratic) coefficients. It is canonical and the
    # shortest: M's first entry has a handful of harmonics where the c-s polynomial has twenty
    # monomials.
    harmonics = {}

    def harmonic(f, kind):
        key = (f, kind)
        if key not in harmonics:
            name = "_".join(str(x).replace("-", "m") for x in f[1:])
            harmonics[key] = sp.Symbol(f"{kind}_{name}", real=True)
        return harmonics[key]

    z = sp.symbols("z0:3")
    top = 6

    def fourier(expr):
        e = expr.subs({c[i]: (z[i] + 1 / z[i]) / 2 for i in range(JOINTS)})
        e = e.subs({s[i]: (z[i] - 1 / z[i]) / (2 * sp.I) for i in range(JOINTS)})
        e = sp.expand(e * sp.Mul(*[z[i] ** top for i in range(JOINTS)]))
        coeffs = {}
        for powers, coeff in sp.Poly(e, *z).terms():
            coeffs[tuple(p - top for p in powers)] = coeff
        out = 0
        for f, coeff in coeffs.items():
            if f == (0,) * JOINTS:
                out += sp.expand(coeff)
                continue
            first = next(x for x in f if x != 0)
            if first < 0:
                continue  # the conjugate of the term at -f
            re, im = sp.expand(coeff).as_real_imag()
            out += 2 * sp.expand(re) * harmonic(f, "cos") - 2 * sp.expand(im) * harmonic(f, "sin")
        return sp.expand(out)

    fm = {}
    for i in range(JOINTS):
        for j in range(i, JOINTS):
            fm[f"m{i}{j}"] = fourier(m_poly[i][j])
    for i in range(JOINTS):
        fm[f"h{i}"] = fourier(h_poly[i])
    for i in range(JOINTS):
        fm[f"g{i}"] = fourier(g_poly[i])
    for (f, _kind) in harmonics:
        if f[0] != 0:
            sys.exit("the closed form depends on q1; a vertical first axis should not")
    variables = [*harmonics.values(), *qd]
    outputs = {name: by_speed(split(expr, variables), qd) for name, expr in fm.items()}

    text = render(constants, outputs, rust, c, s, qd, harmonics)
    if args.check:
        current = OUTPUT.read_text() if OUTPUT.exists() else ""
        if current != text:
            sys.exit(f"{OUTPUT.relative_to(ROOT)} is not what tools/derive_dynamics.py generates; run it and commit the result")
        print(f"{OUTPUT.relative_to(ROOT)} is current ({len(constants)} constants)")
    else:
        OUTPUT.write_text(text)
        print(f"wrote {OUTPUT.relative_to(ROOT)} ({len(constants)} constants)")


def by_speed(expr, qd):
    """`expr` as a sum over the products of joint speeds, each times its trigonometric
    polynomial: six multiplications by speed products instead of one per term."""
    if not expr.has(*qd):
        return expr
    out = sp.Integer(0)
    for powers, coeff in sp.Poly(expr, *qd).terms():
        monomial = sp.Mul(*[v**p for v, p in zip(qd, powers)])
        out += sp.Mul(monomial, coeff, evaluate=False) if coeff.is_Add else monomial * coeff
    return out


def rust_expr(expr, names):
    """Rust for a polynomial expression: products and sums of symbols and exact numbers."""
    if expr.is_Symbol:
        return names.get(expr, expr.name)
    if expr.is_Number:
        value = float(expr)
        if sp.Rational(value) != expr:
            sys.exit(f"{expr} is not exact in f64")
        return repr(value) if "." in repr(value) or "e" in repr(value) else f"{repr(value)}.0"
    if expr.is_Add:
        terms = sorted(expr.args, key=sp.default_sort_key)
        out = rust_expr(terms[0], names)
        for t in terms[1:]:
            coeff, rest = t.as_coeff_Mul()
            if coeff < 0:
                out += f" - {rust_expr(-t, names)}"
            else:
                out += f" + {rust_expr(t, names)}"
        return out
    if expr.is_Mul:
        coeff, rest = expr.as_coeff_Mul()
        factors = [rust_factor(f, names) for f in sorted(sp.Mul.make_args(rest), key=sp.default_sort_key)]
        if coeff == -1:
            return "-" + " * ".join(factors)
        if coeff != 1:
            factors.insert(0, rust_expr(coeff, names))
        return " * ".join(factors)
    if expr.is_Pow and expr.exp.is_Integer and expr.exp > 1:
        base = rust_factor(expr.base, names)
        return " * ".join([base] * int(expr.exp))
    sys.exit(f"cannot write {expr} as Rust")


def rust_factor(expr, names):
    text = rust_expr(expr, names)
    return f"({text})" if expr.is_Add or (expr.is_Number and expr < 0) else text


def harmonic_lines(harmonics, c, s):
    """Rust for every harmonic used, by angle sums from cos q_i, sin q_i (exact to rounding)."""
    needed = sorted({f for (f, _kind) in harmonics})
    lines, known = [], {}

    def single(i, n):
        """(cos, sin) of n q_i for n >= 1, as Rust names, defining what is missing."""
        if n == 1:
            return f"t.c[{i}]", f"t.s[{i}]"
        if (i, n) not in known:
            ch, sh = single(i, n // 2 if n % 2 == 0 else n - 1)
            cl, sl = single(i, n // 2 if n % 2 == 0 else 1)
            name = f"{n}q{i}"
            lines.append(f"    let c{name} = {ch} * {cl} - {sh} * {sl};")
            lines.append(f"    let s{name} = {sh} * {cl} + {ch} * {sl};")
            known[(i, n)] = (f"c{name}", f"s{name}")
        return known[(i, n)]

    for f in needed:
        parts = [(i, n) for i, n in enumerate(f) if n != 0]
        cos_name = harmonics.get((f, "cos"))
        sin_name = harmonics.get((f, "sin"))
        # cos and sin of sum_i n_i q_i, one joint at a time.
        acc = None
        for i, n in parts:
            cn, sn = single(i, abs(n))
            if n < 0:
                sn = f"(-{sn})"
            if acc is None:
                acc = (cn, sn)
            else:
                ca, sa = acc
                acc = (f"({ca} * {cn} - {sa} * {sn})", f"({sa} * {cn} + {ca} * {sn})")
        name = cos_name.name[4:] if cos_name is not None else sin_name.name[4:]
        lines.append(f"    let cos_{name} = {acc[0]};")
        lines.append(f"    let sin_{name} = {acc[1]};")
    return lines


def render(constants, outputs, rust, c, s, qd, harmonics):
    trig_names = {c[i]: f"t.c[{i}]" for i in range(JOINTS)} | {s[i]: f"t.s[{i}]" for i in range(JOINTS)}
    trig_names |= {qd[i]: f"qd[{i}]" for i in range(JOINTS)}
    k_names = {sp.Symbol(f"k{n}"): f"k[{n}]" for n in range(len(constants))}

    lines = [
        "//! GENERATED by `tools/derive_dynamics.py` (sympy " + SYMPY_VERSION + ") from the structure in",
        "//! `params/puma560_params.json`. Do not edit: change the script and run",
        "//! `python3 tools/derive_dynamics.py`; CI runs it with `--check` and fails if this file differs.",
        "//!",
        "//! The rigid-body terms of the three-joint arm, from Lagrange's equations: `M(q)`, the",
        "//! Coriolis and centripetal torque `h = C(q, qd) qd`, and the gravity torque `g(q)`. The",
        f"//! {len(constants)} constants `k` depend on the lengths and mass properties only; `coefficients`",
        "//! computes them once, and `terms` evaluates the model at one state.",
        "",
        "#![allow(clippy::all, clippy::pedantic, unused_parens)]",
        "#![cfg_attr(rustfmt, rustfmt_skip)]",
        "",
        "use super::{ClosedFormInputs, Trig};",
        "",
        f"/// How many constants the closed form has.",
        f"pub(crate) const CONSTANTS: usize = {len(constants)};",
        "",
        "/// The constants of the closed form for the arm `p`.",
        "pub(crate) fn coefficients(p: &ClosedFormInputs) -> [f64; CONSTANTS] {",
        "    [",
    ]
    for n, expr in enumerate(constants):
        lines.append(f"        {rust_expr(sp.expand(expr), rust)}, // k{n}")
    lines += [
        "    ]",
        "}",
        "",
        "/// The upper triangle of `M` (row by row: m00 m01 m02 m11 m12 m22), `h = C qd` and `g`.",
        "#[inline(always)]",
        "pub(crate) fn terms(k: &[f64; CONSTANTS], t: &Trig, qd: &[f64; 3]) -> ([f64; 6], [f64; 3], [f64; 3]) {",
    ]
    order = ["m00", "m01", "m02", "m11", "m12", "m22", "h0", "h1", "h2", "g0", "g1", "g2"]
    exprs = [outputs[name] for name in order]
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"), optimizations="basic")
    names = trig_names | k_names
    lines += harmonic_lines(harmonics, c, s)
    for sym, value in subs:
        lines.append(f"    let {sym} = {rust_expr(value, names)};")
    for name, value in zip(order, reduced):
        lines.append(f"    let {name} = {rust_expr(value, names)};")
    lines += [
        "    ([m00, m01, m02, m11, m12, m22], [h0, h1, h2], [g0, g1, g2])",
        "}",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
