#!/usr/bin/env python3
"""An independent Python reference of navfield (Urakubo 2015, eqs 31-59).

Written from the paper and from the definitions navfield uses; it does not call navfield.

  values   --world W --points N --seed S   V, its gradient and Hessian, and the command u at
                                           random free poses
  simulate --world W [--start x,y,theta]   one continuous closed loop, as `navfield simulate`
  sweep    --world W --starts N --seed S   closed loops from random free starts, in parallel
  bench                                    timings of the figures compared with navfield

The gradient of V is analytic (the chain rule through eqs 33-41, written out below); the
Hessian is the complex step of that analytic gradient, exact to rounding. The loop is
integrated by scipy's LSODA (rtol 1e-8, atol 1e-10, steps of at most 0.05 s), with the
switches of the saddle escape (Sect. 3.3) located as solve_ivp events.

Worlds: the keys of navfield's world files for circles, ellipses and superellipses without
inflation (robot_radius + inflation_margin = 0), κ and λ_s given as numbers.
"""

import argparse
import json
import math
import multiprocessing
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.integrate import solve_ivp

# Controller and supervisor parameters of Sect. 3.4 (navfield's defaults).
ALPHA, BETA, EPS_G, K_L = 10.0, 50.0, 1e-6, 1.0
TAU, TURN_TIME = 0.01, 3.0
# navfield's adaptive loop: tolerances, longest step, stop rules.
RTOL, ATOL, MAX_STEP = 1e-8, 1e-10, 0.05
T_MAX, XY_TOL, YAW_TOL, SETTLED = 400.0, 0.01, 0.01, 0.1
# Complex step for the Hessian.
H_COMPLEX = 1e-30
# Grid for the saddle search, per axis.
SEED_GRID = 100


@dataclass(frozen=True)
class Obstacle:
    """O_i (eq 33) of a superellipse |u/a|^n + |v/b|^n = 1, with its disk (ρ_i, p_i) and q_i."""

    center: tuple
    semi_axes: tuple
    exponent: float
    cos_phi: float
    sin_phi: float
    sign: float  # +1: the inside is the obstacle (O_1..O_M); -1: the outer boundary O_0
    rho: float
    p: tuple
    q: tuple


@dataclass(frozen=True)
class World:
    obstacles: tuple  # O_0 first
    kappa: float
    lambda_s: float
    k_w: float
    goal: tuple  # (x, y, theta)
    start: tuple
    bounds: tuple  # ((x_lo, y_lo), (x_hi, y_hi))


def shape_of(spec):
    """Semi-axes and exponent of a world file's shape."""
    kind = spec["shape"]
    if kind == "circle":
        r = float(spec["radius"])
        return (r, r), 2.0
    a, b = (float(v) for v in spec["semi_axes"])
    return (a, b), 2.0 if kind == "ellipse" else float(spec["exponent"])


def obstacle_of(spec, sign):
    """An obstacle with navfield's defaults: ρ_i 0.8 x the smallest semi-axis (1.6 x the
    largest for the boundary), p_i and q_i at the centre."""
    center = tuple(float(v) for v in spec["center"])
    axes, n = shape_of(spec)
    phi = float(spec.get("rotation", 0.0))
    default_rho = 0.8 * min(axes) if sign > 0 else 1.6 * max(axes)
    return Obstacle(
        center=center,
        semi_axes=axes,
        exponent=n,
        cos_phi=math.cos(phi),
        sin_phi=math.sin(phi),
        sign=sign,
        rho=float(spec.get("disk_radius", default_rho)),
        p=tuple(float(v) for v in spec.get("disk_center", center)),
        q=tuple(float(v) for v in spec.get("star_center", center)),
    )


def boundary_bounds(o):
    """The box around O_0, from 720 points of its boundary (as navfield samples it)."""
    (a, b), n = o.semi_axes, o.exponent
    phi = 2.0 * math.pi * np.arange(720) / 720
    c, s = np.cos(phi), np.sin(phi)
    r = (np.abs(c / a) ** n + np.abs(s / b) ** n) ** (-1.0 / n)
    x = o.center[0] + o.cos_phi * r * c - o.sin_phi * r * s
    y = o.center[1] + o.sin_phi * r * c + o.cos_phi * r * s
    return (x.min(), y.min()), (x.max(), y.max())


def load_world(path):
    """Reads a navfield world file (numbers may be strings: YAML 1.1 reads 1.0e6 as one)."""
    doc = yaml.safe_load(Path(path).read_text())
    if float(doc.get("robot_radius", 0.0)) + float(doc.get("inflation_margin", 0.0)) != 0.0:
        sys.exit("reference.py: inflated worlds are not supported")
    nav = doc.get("navigation", {})
    if "auto" in (nav.get("kappa", "auto"), nav.get("lambda_s", "auto")):
        sys.exit("reference.py: kappa and lambda_s must be numbers")
    boundary = obstacle_of(doc["boundary"], -1.0)
    obstacles = (boundary,) + tuple(obstacle_of(s, 1.0) for s in doc.get("obstacles", []))
    return World(
        obstacles=obstacles,
        kappa=float(nav["kappa"]),
        lambda_s=float(nav["lambda_s"]),
        k_w=float(nav.get("k_w", 0.1)),
        goal=tuple(float(v) for v in doc["goal"]),
        start=tuple(float(v) for v in doc["start"]),
        bounds=boundary_bounds(boundary),
    )


# --- The navigation function: values only -------------------------------------------------


def level(o, x, y):
    """|u/a|^n + |v/b|^n, (u, v) the offset from the centre in the shape's frame."""
    dx, dy = x - o.center[0], y - o.center[1]
    u = dx * o.cos_phi + dy * o.sin_phi
    v = -dx * o.sin_phi + dy * o.cos_phi
    (a, b), n = o.semi_axes, o.exponent
    return (u * u / (a * a)) ** (n / 2) + (v * v / (b * b)) ** (n / 2)


def clearance(world, x, y):
    """min_i O_i(r) (eq 33): positive exactly in free space."""
    return min(o.sign * (level(o, x, y) - 1.0) for o in world.obstacles)


def model_point(world, x, y):
    """r̂ of eq 37, with s_i of eq 38 and T_i of eqs 34-35."""
    gx, gy = world.goal[0], world.goal[1]
    d2 = (x - gx) ** 2 + (y - gy) ** 2
    ls = [level(o, x, y) for o in world.obstacles]
    values = [o.sign * (l - 1.0) for o, l in zip(world.obstacles, ls)]
    hx, hy = x, y
    for i, (o, l) in enumerate(zip(world.obstacles, ls)):
        beta_i = d2 * math.prod(v for j, v in enumerate(values) if j != i)
        s = beta_i / (beta_i + world.lambda_s * values[i])  # eq 38
        dqx, dqy = x - o.q[0], y - o.q[1]
        dist = math.hypot(dqx, dqy)
        # eqs 34-35: 1 + O_i = 1 - O_0 = the level l; T_0 -> p_0 at q_0.
        k = o.rho * l / dist if dist > 0.0 else 0.0
        hx += s * (dqx * k + o.p[0] - x)  # eq 37
        hy += s * (dqy * k + o.p[1] - y)
    return hx, hy


def potential(world, x, y, e):
    """V of eq 40 at position (x, y) and heading error e (V_n of eq 36 at e = 0)."""
    hx, hy = model_point(world, x, y)
    gx, gy = world.goal[0], world.goal[1]
    n2 = (hx - gx) ** 2 + (hy - gy) ** 2
    prod_hat = math.prod(
        o.sign * ((hx - o.p[0]) ** 2 + (hy - o.p[1]) ** 2 - o.rho**2) for o in world.obstacles
    )  # eq 39
    w = world.k_w / (world.k_w + n2)  # eq 41
    a = n2 + w * e * e
    return a / (a**world.kappa + prod_hat) ** (1.0 / world.kappa)  # eq 40


# --- The navigation function: the analytic gradient ---------------------------------------
# Written with + - * / and ** only, so that it also runs on complex numbers (complex step).


def level_gradient(o, x, y):
    """The level l of the shape and ∂l/∂(x, y)."""
    dx, dy = x - o.center[0], y - o.center[1]
    c, s = o.cos_phi, o.sin_phi
    u, v = dx * c + dy * s, -dx * s + dy * c
    (a, b), n = o.semi_axes, o.exponent
    l = (u * u / (a * a)) ** (n / 2) + (v * v / (b * b)) ** (n / 2)
    lu = n * u * (u * u) ** (n / 2 - 1) / a**n
    lv = n * v * (v * v) ** (n / 2 - 1) / b**n
    return l, (lu * c - lv * s, lu * s + lv * c)


def disk_map(o, x, y, l, dl):
    """T_i (eqs 34-35, with 1 + O_i = 1 - O_0 = l) and its Jacobian ∂T_i/∂r, rows by output."""
    dqx, dqy = x - o.q[0], y - o.q[1]
    d2 = dqx * dqx + dqy * dqy
    if d2 == 0:
        # T_0 -> p_0 at q_0, where s_0 and its gradient vanish (q_0 is the goal in these worlds).
        return (o.p[0], o.p[1]), ((0.0, 0.0), (0.0, 0.0))
    dist = d2**0.5
    k = o.rho * l / dist
    # ∂(l d/|d|)/∂r = d ∇lᵀ/|d| + l (I/|d| - d dᵀ/|d|³), times ρ_i.
    f = o.rho / dist
    jac = (
        (f * (dqx * dl[0] + l * (1 - dqx * dqx / d2)), f * (dqx * dl[1] - l * dqx * dqy / d2)),
        (f * (dqy * dl[0] - l * dqx * dqy / d2), f * (dqy * dl[1] + l * (1 - dqy * dqy / d2))),
    )
    return (dqx * k + o.p[0], dqy * k + o.p[1]), jac


def product_except(values, grads, i):
    """Π_{j≠i} O_j and its gradient, by the product rule."""
    p, gp = 1.0, (0.0, 0.0)
    for j, (v, g) in enumerate(zip(values, grads)):
        if j != i:
            gp = (gp[0] * v + p * g[0], gp[1] * v + p * g[1])
            p = p * v
    return p, gp


def model_point_jacobian(world, x, y):
    """r̂ (eq 37) and its Jacobian ∂r̂/∂r (rows by output)."""
    gx, gy = world.goal[0], world.goal[1]
    d2 = (x - gx) ** 2 + (y - gy) ** 2
    dd2 = (2 * (x - gx), 2 * (y - gy))
    terms = [level_gradient(o, x, y) for o in world.obstacles]
    values = [o.sign * (l - 1.0) for o, (l, _) in zip(world.obstacles, terms)]  # eq 33
    grads = [(o.sign * dl[0], o.sign * dl[1]) for o, (_, dl) in zip(world.obstacles, terms)]
    lam = world.lambda_s
    hx, hy = x, y
    j11, j12, j21, j22 = 1.0, 0.0, 0.0, 1.0
    for i, (o, (l, dl)) in enumerate(zip(world.obstacles, terms)):
        p, gp = product_except(values, grads, i)
        beta_i = d2 * p
        dbeta = (dd2[0] * p + d2 * gp[0], dd2[1] * p + d2 * gp[1])
        den = beta_i + lam * values[i]
        s = beta_i / den  # eq 38
        ds = tuple(lam * (values[i] * db - beta_i * dv) / den**2 for db, dv in zip(dbeta, grads[i]))
        (tx, ty), dt = disk_map(o, x, y, l, dl)
        # r̂ = r + Σ s_i (T_i - r)  (eq 37)
        hx, hy = hx + s * (tx - x), hy + s * (ty - y)
        j11 += (tx - x) * ds[0] + s * (dt[0][0] - 1)
        j12 += (tx - x) * ds[1] + s * dt[0][1]
        j21 += (ty - y) * ds[0] + s * dt[1][0]
        j22 += (ty - y) * ds[1] + s * (dt[1][1] - 1)
    return (hx, hy), ((j11, j12), (j21, j22))


def potential_gradient(world, x, y, e):
    """V (eq 40) and its gradient ∂V/∂(x, y, e), analytic."""
    (hx, hy), jac = model_point_jacobian(world, x, y)
    gx, gy = world.goal[0], world.goal[1]
    rx, ry = hx - gx, hy - gy
    n2 = rx * rx + ry * ry
    # Π_i Ô_i(r̂) (eq 39) and its gradient in r̂.
    o_hat = [o.sign * ((hx - o.p[0]) ** 2 + (hy - o.p[1]) ** 2 - o.rho**2) for o in world.obstacles]
    do_hat = [(o.sign * 2 * (hx - o.p[0]), o.sign * 2 * (hy - o.p[1])) for o in world.obstacles]
    prod_hat, _ = product_except(o_hat, do_hat, -1)
    dprod = [0.0, 0.0]
    for i in range(len(o_hat)):
        p, _ = product_except(o_hat, do_hat, i)
        dprod[0] += p * do_hat[i][0]
        dprod[1] += p * do_hat[i][1]
    k_w, kappa = world.k_w, world.kappa
    w = k_w / (k_w + n2)  # eq 41
    dw = -k_w / (k_w + n2) ** 2  # ∂w/∂(‖r̂‖²)
    a = n2 + w * e * e
    da = (2 * rx * (1 + dw * e * e), 2 * ry * (1 + dw * e * e))
    big_d = a**kappa + prod_hat
    v = a / big_d ** (1 / kappa)  # eq 40
    # ∂V/∂a = Π Ô D^(-1/κ-1), ∂V/∂Π = -(a/κ) D^(-1/κ-1), D = a^κ + Π Ô.
    f = big_d ** (-1 / kappa - 1)
    dv_hat = (f * (prod_hat * da[0] - a / kappa * dprod[0]), f * (prod_hat * da[1] - a / kappa * dprod[1]))
    dv_x = jac[0][0] * dv_hat[0] + jac[1][0] * dv_hat[1]
    dv_y = jac[0][1] * dv_hat[0] + jac[1][1] * dv_hat[1]
    dv_e = f * prod_hat * 2 * w * e
    return v, (dv_x, dv_y, dv_e)


def potential_hessian(world, x, y, e):
    """V, ∇V and the Hessian P (Sect. 2.2): the complex step of the analytic gradient."""
    v, grad = potential_gradient(world, x, y, e)
    columns = []
    for k in range(3):
        q = [complex(x), complex(y), complex(e)]
        q[k] += 1j * H_COMPLEX
        _, g = potential_gradient(world, *q)
        columns.append([gi.imag / H_COMPLEX for gi in g])
    hess = np.array(columns).T
    return v, np.array(grad), 0.5 * (hess + hess.T)


# --- Saddles of V_n -------------------------------------------------------------------------


@dataclass(frozen=True)
class Saddle:
    x: float
    y: float
    value: float  # V(z_si) = V_n there
    theta_d: float  # θ_si relative to the goal heading, in (-π/2, π/2]


def wrap(a):
    """a wrapped into (-π, π]."""
    w = math.fmod(a, 2 * math.pi)
    w = w + 2 * math.pi if w < 0 else w
    return w - 2 * math.pi if w > math.pi else w


def newton(world, x, y, max_step):
    """Newton's method on ∇V_n = 0 from (x, y); the point, or None if it does not converge."""
    for _ in range(60):
        _, g, h = potential_hessian(world, x, y, 0.0)
        try:
            dx, dy = np.linalg.solve(h[:2, :2], -g[:2])
        except np.linalg.LinAlgError:
            return None
        norm = math.hypot(dx, dy)
        if not math.isfinite(norm):
            return None
        if norm > max_step:
            dx, dy = dx * max_step / norm, dy * max_step / norm
        while clearance(world, x + dx, y + dy) <= 0.0:
            dx, dy = 0.5 * dx, 0.5 * dy
            if math.hypot(dx, dy) < 1e-15:
                return None
        x, y = x + dx, y + dy
        if math.hypot(dx, dy) < 1e-13 * (1 + math.hypot(x, y)):
            break
    _, g, h = potential_hessian(world, x, y, 0.0)
    return (x, y) if np.linalg.norm(g[:2]) < 1e-9 * np.linalg.norm(h[:2, :2]) + 1e-12 else None


def gradient_minima(world):
    """Free points of a SEED_GRID² grid where ‖∇V_n‖ is least among their 8 neighbours."""
    (x0, y0), (x1, y1) = world.bounds
    xs, ys = np.linspace(x0, x1, SEED_GRID + 1), np.linspace(y0, y1, SEED_GRID + 1)
    norm = np.full((len(xs), len(ys)), np.nan)
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            if clearance(world, x, y) > 0.0:
                _, g = potential_gradient(world, x, y, 0.0)
                norm[i, j] = math.hypot(g[0], g[1])
    seeds = []
    for i in range(1, SEED_GRID):
        for j in range(1, SEED_GRID):
            block = norm[i - 1 : i + 2, j - 1 : j + 2]
            if np.isfinite(norm[i, j]) and norm[i, j] <= np.nanmin(block):
                seeds.append((xs[i], ys[j]))
    return seeds, math.hypot(xs[1] - xs[0], ys[1] - ys[0])


def saddles(world):
    """The saddles S_i of V_n, each with θ_si (the negative eigenvalue's eigenvector, Sect. 3.3)
    taken as the direction of that axis nearest the goal heading."""
    seeds, step = gradient_minima(world)
    found = []
    for sx, sy in seeds:
        p = newton(world, sx, sy, step)
        if p is None or any(math.hypot(p[0] - q.x, p[1] - q.y) <= 1e-6 for q in found):
            continue
        v, _, h = potential_hessian(world, p[0], p[1], 0.0)
        lam, vec = np.linalg.eigh(h[:2, :2])
        if lam[0] < 0.0 < lam[1] and 1.0 - v > 1e-9:
            theta_s = math.atan2(vec[1, 0], vec[0, 0])
            d = wrap(2 * (theta_s - world.goal[2])) / 2
            found.append(Saddle(p[0], p[1], v, d + math.pi if d <= -math.pi / 2 else d))
    return sorted(found, key=lambda s: (s.x, s.y))


# --- The control law (eqs 42-43, 51, 54) ---------------------------------------------------


def command(world, z, theta_ref):
    """ũ_L of eq 54 (u_L of eq 51 for θ_d = 0) at z = (z1, z2, θ) for the heading reference
    theta_ref, and Ṽ (eq 53) there."""
    x, y, theta = z
    v, (gx, gy, ge) = potential_gradient(world, x, y, theta - theta_ref)
    c, s = math.cos(theta), math.sin(theta)
    bt1, bt2 = c * gx + s * gy, ge  # Bᵀ∇V (eq 31)
    ad = s * gx - c * gy  # (ad_b1 b2)ᵀ∇V (eq 32)
    g = math.hypot(bt1, bt2)  # eq 12
    h = g * g + EPS_G * v * math.sqrt(g)  # eq 43
    beta_hat = -BETA * ad / h if h > 0.0 else 0.0  # eq 10
    m1 = ALPHA * bt1 + beta_hat * bt2  # (αI + β̂J)Bᵀ∇V, J of eq 9
    m2 = -beta_hat * bt1 + ALPHA * bt2
    k = K_L / (1.0 + math.hypot(m1, m2))  # eq 51
    return (-k * m1, -k * m2), v


def goal_heading(world, theta0):
    """The goal heading unwrapped against the start heading."""
    return theta0 - wrap(theta0 - world.goal[2])


# --- The saddle escape (Sect. 3.3) -------------------------------------------------------
# A step is (number, saddle, t0): 1 descend, 2 turn in (eq 56), 3 escape, 4 turn out (eq 57).


def theta_d(step, sads, t):
    """θ_d and dθ_d/dt in a step (eqs 56-57)."""
    number, i, t0 = step
    if number == 1:
        return 0.0, 0.0
    target = sads[i].theta_d
    if number == 3:
        return target, 0.0
    a = math.pi * min(max((t - t0) / TURN_TIME, 0.0), 1.0)
    rate = target / 2 * math.pi / TURN_TIME * math.sin(a) if t - t0 < TURN_TIME else 0.0
    if number == 2:
        return target / 2 * (1 - math.cos(a)), rate  # eq 56
    return target / 2 * (1 + math.cos(a)), -rate  # eq 57


def entry_terms(world, sads, heading, z):
    """Per saddle S_i, <= 0 where z ∈ R_i (eq 52) and V(z) > V(z_si): step 1 ends."""
    v = potential(world, z[0], z[1], z[2] - heading)
    return [max(math.hypot(z[0] - s.x, z[1] - s.y) - TAU, s.value - v) for s in sads]


def switch_function(world, sads, heading, step, t, z):
    """<= 0 where the step ends; continuous along a run (for solve_ivp's event location)."""
    number, i, t0 = step
    x, y, theta = z
    if number in (2, 4):
        return t0 + TURN_TIME - t
    if number == 1:
        return min(entry_terms(world, sads, heading, z), default=math.inf)
    # Step 3 ends where Ṽ(z, θ_si) <= V(z_si) or z ∈ R_j, j ≠ i.
    s = sads[i]
    v = potential(world, x, y, theta - heading - s.theta_d)
    others = [math.hypot(x - o.x, y - o.y) - TAU for j, o in enumerate(sads) if j != i]
    return min([v - s.value, *others])


def next_step(world, sads, heading, step, t, z):
    """The step after `step`, entered at time t."""
    number, i, _ = step
    if number == 1:
        terms = entry_terms(world, sads, heading, z)
        return 2, terms.index(min(terms)), t  # the saddle whose R_i was entered
    return number % 4 + 1, i, t


# --- The closed loop ----------------------------------------------------------------------


def errors(world, heading, z):
    """Position and heading errors from the goal."""
    return math.hypot(z[0] - world.goal[0], z[1] - world.goal[1]), abs(z[2] - heading)


def advance(world, sads, heading, step, t, z, summary):
    """Applies steps 1-4 at time t while the current step's exit condition holds; counts the
    entries into step 2 and the intervals of step 3 in `summary`."""
    for _ in range(4):
        if switch_function(world, sads, heading, step, t, z) > 0.0:
            break
        new = next_step(world, sads, heading, step, t, z)
        if step[0] == 1:
            summary["saddle_entries"] += 1
        if new[0] == 3:
            summary["escape_intervals"].append([t, None])
        if step[0] == 3:
            summary["escape_intervals"][-1][1] = t
        step = new
    return step


def tolerance_event(world, heading, scale):
    """<= 0 where z is within `scale` times the tolerances of "reached"."""

    def excess(_t, z):
        p, h = errors(world, heading, z)
        return max(p - scale * XY_TOL, h - scale * YAW_TOL)

    excess.direction = -1
    return excess


def segment(world, sads, heading, step, t, z, events):
    """Integrates eq 54 in eq 31 through one step of the supervisor from (t, z): a turn to its
    end, steps 1 and 3 until they end (a switch event, the last of `events`) or T_MAX."""
    turning = step[0] in (2, 4)

    def rhs(tt, y):
        th_d, rate = theta_d(step, sads, tt)
        (u1, u2), _ = command(world, y, heading + th_d)
        return [u1 * math.cos(y[2]), u1 * math.sin(y[2]), u2 + rate]

    def switch(tt, y):
        return switch_function(world, sads, heading, step, tt, y)

    switch.terminal, switch.direction = True, -1
    t_stop = min(step[2] + TURN_TIME, T_MAX) if turning else T_MAX
    return solve_ivp(rhs, (t, t_stop), z, method="LSODA", rtol=RTOL, atol=ATOL,
                     max_step=MAX_STEP, events=events + ([] if turning else [switch]))


def collision(world):
    """min_i O_i: the run stops where it reaches 0."""

    def event(_t, z):
        return clearance(world, z[0], z[1])

    event.terminal = True
    return event


def simulate(world, sads, start):
    """One continuous run from `start`; a summary like `navfield simulate`'s: the first time
    within the tolerances, located; the run stops settled within a tenth of them, at a
    collision, or at T_MAX."""
    started = time.perf_counter()
    heading = goal_heading(world, start[2])
    summary = {"reached": False, "time_to_goal_s": None, "saddle_entries": 0, "escape_intervals": []}
    settled, arrived = tolerance_event(world, heading, SETTLED), tolerance_event(world, heading, 1.0)
    settled.terminal = True
    events = [settled, arrived, collision(world)]
    t, z, steps, collided = 0.0, np.array(start, dtype=float), 0, False
    step = advance(world, sads, heading, (1, 0, 0.0), t, z, summary)
    if arrived(t, z) <= 0.0:
        summary["time_to_goal_s"] = 0.0
    while t < T_MAX and settled(t, z) > 0.0:
        sol = segment(world, sads, heading, step, t, z, events)
        if sol.status < 0:
            break
        steps += len(sol.t) - 1
        t, z = float(sol.t[-1]), sol.y[:, -1]
        done, within, collided = (len(e) > 0 for e in sol.t_events[:3])
        if within and summary["time_to_goal_s"] is None:
            summary["time_to_goal_s"] = float(sol.t_events[1][0])
        if done or collided:
            break
        step = advance(world, sads, heading, step, t, z, summary)
    for interval in summary["escape_intervals"]:
        interval[1] = t if interval[1] is None else interval[1]
    p, h = errors(world, heading, z)
    summary.update(
        reached=not collided and p < XY_TOL and h < YAW_TOL and summary["time_to_goal_s"] is not None,
        collided=collided,
        final_position_error_m=p,
        final_heading_error_rad=h,
        t_end=t,
        steps=steps,
        wall_ms=(time.perf_counter() - started) * 1e3,
    )
    return summary


def random_poses(world, n, rng):
    """n poses uniform over the free part of the world's box, headings in (-π, π]."""
    (x0, y0), (x1, y1) = world.bounds
    poses = []
    while len(poses) < n:
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        theta = math.pi - rng.uniform(0.0, 2 * math.pi)
        if clearance(world, x, y) > 0.0:
            poses.append((x, y, theta))
    return poses


def _run(args):
    world, sads, start = args
    return simulate(world, sads, start)


def sweep(world, sads, starts, processes=2):
    """Runs from every start, in `processes` processes; a summary like `navfield sweep`'s
    (its wall time, like navfield's, without the saddle search)."""
    started = time.perf_counter()
    with multiprocessing.Pool(processes) as pool:
        runs = pool.map(_run, [(world, sads, s) for s in starts], chunksize=1)
    times = sorted(r["time_to_goal_s"] for r in runs if r["reached"])
    return {
        "runs": len(runs),
        "reached": sum(r["reached"] for r in runs),
        "collisions": sum(r["collided"] for r in runs),
        "saddle_entries": sum(r["saddle_entries"] for r in runs),
        "median_time_to_goal_s": times[round((len(times) - 1) * 0.5)] if times else None,
        "max_time_to_goal_s": times[-1] if times else None,
        "wall_ms": (time.perf_counter() - started) * 1e3,
    }


# --- Subcommands --------------------------------------------------------------------------


def values(world, n, seed):
    """V, ∇V, the Hessian and the command at n random free poses."""
    out = []
    for x, y, theta in random_poses(world, n, np.random.default_rng(seed)):
        heading = goal_heading(world, theta)
        v, grad, hess = potential_hessian(world, x, y, theta - heading)
        u, _ = command(world, (x, y, theta), heading)
        out.append(
            {"pose": [x, y, theta], "v": v, "gradient": grad.tolist(), "hessian": hess.tolist(),
             "u1": u[0], "u2": u[1]}
        )
    return out


def per_evaluation_us(f, poses, repeats=5):
    """Median over `repeats` of the mean time of f over `poses`, µs."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for q in poses:
            f(*q)
        times.append((time.perf_counter() - t0) / len(poses) * 1e6)
    return statistics.median(times)


def bench(worlds_dir, starts, seed, loops):
    """The timings compared with navfield's: per evaluation (Case 2), the paper's two loops
    (median of `loops` runs) and a sweep of `starts` random Case 2 starts."""
    case1, case2 = load_world(worlds_dir / "case1.yaml"), load_world(worlds_dir / "case2.yaml")
    rng = np.random.default_rng(7)
    poses = [(x, y, rng.uniform(-3.0, 3.0)) for x, y, _ in random_poses(case2, 256, rng)]
    figures = {
        "v_gradient_us": per_evaluation_us(lambda x, y, e: potential_gradient(case2, x, y, e), poses),
        "v_hessian_us": per_evaluation_us(lambda x, y, e: potential_hessian(case2, x, y, e), poses),
    }
    for name, world in (("case1", case1), ("case2", case2)):
        sads = saddles(world)
        runs = [simulate(world, sads, world.start) for _ in range(loops)]
        figures[f"{name}_loop_ms"] = statistics.median(r["wall_ms"] for r in runs)
        figures[f"{name}_loop"] = {k: runs[0][k] for k in ("reached", "time_to_goal_s", "escape_intervals")}
    result = sweep(case2, saddles(case2), random_poses(case2, starts, np.random.default_rng(seed)))
    figures["case2_sweep_ms"] = result["wall_ms"]
    figures["case2_sweep"] = result
    return figures


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("values")
    p.add_argument("--world", required=True)
    p.add_argument("--points", type=int, default=20)
    p.add_argument("--seed", type=int, default=1)
    p = sub.add_parser("simulate")
    p.add_argument("--world", required=True)
    p.add_argument("--start", help="--start=x,y,theta (default: the world file's start)")
    p = sub.add_parser("sweep")
    p.add_argument("--world", required=True)
    p.add_argument("--starts", type=int, default=200)
    p.add_argument("--seed", type=int, default=1)
    p = sub.add_parser("bench")
    p.add_argument("--worlds", default=str(Path(__file__).resolve().parent.parent / "config" / "worlds"))
    p.add_argument("--starts", type=int, default=200)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--loops", type=int, default=3)
    args = parser.parse_args()
    if args.command == "bench":
        result = bench(Path(args.worlds), args.starts, args.seed, args.loops)
    else:
        world = load_world(args.world)
        if args.command == "values":
            result = values(world, args.points, args.seed)
        elif args.command == "simulate":
            start = tuple(float(v) for v in args.start.split(",")) if args.start else world.start
            result = simulate(world, saddles(world), start)
        else:
            starts = random_poses(world, args.starts, np.random.default_rng(args.seed))
            result = sweep(world, saddles(world), starts)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
