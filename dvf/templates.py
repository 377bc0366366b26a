"""Commented scene and sweep files to start from (``dvf new scene|sweep --kind KIND``).

Each template runs as written (the tests run every one) and says in its comments
what each key means and what to change; ``docs/formats.md`` has every key.
"""

from dataclasses import dataclass

from .registry import Registry


@dataclass(frozen=True)
class Template:
    """A file to start from: its kind's ``name``, a one-line ``description``, ``text``."""

    name: str
    description: str
    text: str

    def header(self, what):
        """The first line of the file, which marks it as this template (``what``: scene or
        sweep): dvf replaces a file only when it begins with it."""
        return f"# dvf new {what} --kind {self.name}: {self.description}"


_CHANNEL = '''
# Layers 1..N from plate A to plate B, coupled only by Coulomb friction (docs/model.md).
layers = 1000          # N
width = 0.001          # d, the layer width (m)
density = 1500.0       # rho (kg/m3): a number, or a list of N values
pressure = 100.0       # P, applied by plate A (Pa)
mu_d = 0.3             # dynamic friction: a number, or N+1 values (interfaces 0..N)
mu_s = 0.5             # static friction, same form; mu_d <= mu_s everywhere
gravity = 9.81         # g (m/s2) along the flow (tilt = 0: a vertical channel)
plate_a = "rough"      # "rough" (at rest, with friction) or "smooth" (none)
plate_b = "rough"

[profile]              # the initial velocities
kind = "white"         # graded, parabola, white, random_walk, fbm, smooth, values
mean = 5.0             # m/s
amplitude = 1.0        # m/s: the standard deviation of each layer's velocity
seed = 1               # the master seed; dvf run --member K runs member K of its stream

[run]
t_end = 100.0          # s
samples = 61           # output times
spacing = "log"        # "linear" (0..t_end) or "log" (t_first..t_end)
t_first = 1e-4         # the first log-spaced time (s)
'''

_INCLINE = '''
# A stack on an incline at rest: plate A (the free surface's lid) smooth, plate B (the
# bed) rough; the slope is 90 - tilt degrees. Layers 1..N from the top.
layers = 40
width = 0.01           # m
density = 1500.0       # kg/m3
pressure = 2000.0      # P on the top layer (Pa)
mu_d = 0.25
mu_s = 0.4
tilt = 20.0            # degrees between the flow and gravity
plate_a = "smooth"
plate_b = "rough"
onset = "ratio"        # which overloaded interface slips first: "ratio" or "shallowest"

[profile]
kind = "values"        # at rest: every layer's velocity given
values = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
          0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
          0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
          0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

[run]
t_end = 1.0            # s
samples = 21
'''

_PIPE = '''
# Coaxial shells in a pipe: shell 1 the central rod round a frictionless axis (plate A,
# smooth), the wall plate B; the pipe runs along gravity (docs/model.md, E12).
geometry = "pipe"
layers = 200           # shells
width = 0.001          # the shell thickness (m)
density = 1500.0
pressure = 100.0       # uniform across the section (Pa)
mu_d = 0.3
mu_s = 0.5
plate_a = "smooth"     # the axis
plate_b = "rough"      # the wall

[profile]
kind = "white"
mean = 2.0
amplitude = 0.5
seed = 1

[run]
t_end = 10.0
samples = 41
spacing = "log"
t_first = 1e-4
'''

_MU_OF_I = '''
# Rate-dependent friction mu(I) = mu_s + (mu_2 - mu_s) / (1 + i_0 / I) on an incline
# with a free surface: glass beads (Jop, Forterre and Pouliquen, Nature 441 (2006) 727).
# Between atan(mu_s) = 20.9 and atan(mu_2) = 32.76 degrees of slope the flow tends to
# the discrete Bagnold profile (docs/model.md, E10); below it arrests, above it
# accelerates. It runs on the stepping solver (the default for mu(I)).
layers = 40
width = 0.001          # m
density = 1500.0       # kg/m3
pressure = 0.0         # a free surface at plate A
mu_s = 0.38186         # tan(20.9 deg); mu_d is not given with mu(I)
tilt = 65.0            # 90 - the slope: a 25 degree slope
plate_a = "smooth"
plate_b = "rough"

[friction]
law = "mu_of_i"
mu_2 = 0.64347         # tan(32.76 deg)
i_0 = 0.279

[profile]
kind = "white"         # any initial flow: the steady state does not depend on it
mean = 0.1
amplitude = 0.02
seed = 1

[run]
t_end = 20.0           # s
samples = 41
dt = 0.01              # the implicit step (s)
'''

_PACKING = '''
# Friction that follows the packing (docs/model.md, "Friction that follows the packing"):
# each interface's solid fraction phi relaxes while it slips towards phi_eq = phi_c,
# and raises its friction by K (phi - phi_eq). A dense start (phi_0 > phi_c) softens
# where it shears: on this mu(I) incline the slip first sits on the interface at the
# rough base, then the band widens as the critical state spreads. Stepping solver only.
layers = 40
width = 0.001          # m
density = 1500.0       # kg/m3
pressure = 0.0         # a free surface at plate A
mu_s = 0.38186         # tan(20.9 deg)
tilt = 65.0            # a 25 degree slope
plate_a = "smooth"
plate_b = "rough"

[friction]
law = "mu_of_i"
mu_2 = 0.64347         # tan(32.76 deg)
i_0 = 0.279

[packing]
phi_0 = 0.62           # the packing at t = 0 (a number, or N + 1 values)
phi_c = 0.6            # the critical packing
dilatancy = 4.0        # K
a = 0.0                # phi_eq = phi_c - a I

[profile]
kind = "values"        # from rest
values = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
          0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
          0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
          0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

[run]
t_end = 20.0           # s
samples = 41
spacing = "log"
t_first = 0.01
dt = 0.001             # the implicit step (s)
'''

#: scene files to start from
SCENES = Registry("scene template", (
    Template("channel", "a white-noise channel between rough plates (the exact solver)",
             _CHANNEL),
    Template("incline", "a stack at rest on an incline, smooth on top, rough below", _INCLINE),
    Template("pipe", "coaxial shells in a pipe along gravity", _PIPE),
    Template("mu_of_i", "mu(I) friction on an incline with a free surface", _MU_OF_I),
    Template("packing", "a dense mu(I) incline whose friction follows the packing: a shear "
             "band", _PACKING),
))

_COARSENING = '''
# Plug growth against roughness: extremal plugs grow as t^(1/(1+H)) (docs/model.md, E9):
# white noise (H = -1/2) as t^2, a random walk (H = 1/2) as t^(2/3). dvf fit measures
# the exponent with its interval beside that prediction.
[sweep]
name = "coarsening"
members = 20           # per grid point: more members, narrower intervals
seed = 1               # the master seed: member k of point p draws SeedSequence(seed, (p, k))

[base]                 # a scene (every key of a scene file)
layers = 1000
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
[base.profile]
kind = "white"
mean = 5.0
amplitude = 1.0
[base.run]
t_end = 1000.0
samples = 61
spacing = "log"
t_first = 1e-5

[grid]                 # the sweep is the product of these lists
layers = [300, 1000, 3000]
"profile.kind" = ["white", "random_walk"]
'''

_GRADED = '''
# The paper's eq. (8), docs/model.md E2: a graded profile becomes one plug at
# T = rho d / (2 mu_d P) sum_m (v0_m - v0_1); dvf fit checks every member's T against
# it and fits median T against N.
[sweep]
name = "graded"
members = 20
seed = 1

[base]
layers = 100
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
[base.profile]
kind = "graded"
mean = 5.0             # above amplitude / 2: every layer faster than the plates (E2 needs it)
amplitude = 1.0
random = true          # sorted uniform draws (false: a fixed power-law grading)
[base.run]
t_end = 1000.0
samples = 61
spacing = "log"
t_first = 1e-5

[grid]
layers = [30, 100, 300, 1000]
'''

_MU_OF_I_SWEEP = '''
# mu(I) on an incline over the slope (90 - tilt degrees): arrest below 20.9 degrees,
# the Bagnold profile between 20.9 and 32.76, acceleration above (docs/model.md,
# "Three regimes"). dvf fit prints the regime measured beside the one predicted.
[sweep]
name = "incline_mu_of_i"
members = 2
seed = 1

[base]
layers = 40
width = 0.001
density = 1500.0
pressure = 0.0         # a free surface
mu_s = 0.38186         # tan(20.9 deg)
tilt = 65.0
plate_a = "smooth"
plate_b = "rough"
[base.friction]
law = "mu_of_i"
mu_2 = 0.64347         # tan(32.76 deg)
i_0 = 0.279
[base.profile]
kind = "white"
mean = 0.1
amplitude = 0.02
[base.run]
t_end = 20.0
samples = 41
dt = 0.01

[grid]
tilt = [75.0, 65.0, 50.0]   # slopes of 15, 25 and 40 degrees

[output]
velocity = true        # keep the profiles: dvf fit measures the flow against E10 from them
'''

#: sweep files to start from
SWEEPS = Registry("sweep template", (
    Template("coarsening", "plug growth on white noise and random walks at three N",
             _COARSENING),
    Template("graded", "graded profiles: the time to one plug against N (eq. 8)", _GRADED),
    Template("mu_of_i", "mu(I) on an incline at three slopes: the three regimes",
             _MU_OF_I_SWEEP),
))


def text(what, kind):
    """The file ``dvf new WHAT --kind KIND`` writes (``what``: scene or sweep)."""
    template = (SCENES if what == "scene" else SWEEPS).get(kind, key="--kind")
    return template.header(what) + "\n" + template.text.lstrip("\n")
