"""Interactive sessions: a person drives a simulated robot with a gamepad (or the keyboard, or a script),
optionally taking over from a model (shared autonomy), and every frame is recorded (docs/teleop.md).

Modules, one job each: :mod:`~autoop.teleop.devices` (the input-device protocol, the scripted device),
:mod:`~autoop.teleop.pygame_devices` (gamepad, keyboard; needs pygame), :mod:`~autoop.teleop.bindings` (the
dead-man, takeover and hand-back controls), :mod:`~autoop.teleop.mapping` (gamepad state -> command through
the schema's bindings), :mod:`~autoop.teleop.persons` (the person in the scene), :mod:`~autoop.teleop.session`
(the 50 Hz loop and its recording).
"""

from autoop.teleop.bindings import SessionButtons
from autoop.teleop.devices import DEVICES, GamepadState, InputDevice, ScriptedDevice, ScriptEvent, open_device
from autoop.teleop.mapping import GamepadMapper, axes_for
from autoop.teleop.persons import DrivenPerson, ReplayedPerson, SimulatedPerson
from autoop.teleop.session import SessionConfig, SessionReport, TickInfo, run_session
