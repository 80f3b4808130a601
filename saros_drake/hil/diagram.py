"""The HIL diagram: SAROS with the EPOS link, under the same port names."""

import dataclasses
import math
import socket
from collections.abc import Mapping
from dataclasses import dataclass, field

from pydrake.geometry import Meshcat
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, LogVectorOutput, PassThrough, VectorLogSink

from saros_drake.config import ConfigError, SarosConfig
from saros_drake.diagram import INPUT_NAMES, OUTPUT_NAMES, Saros, add_saros, build_exported
from saros_drake.hil.auth import Signer, load_key
from saros_drake.hil.publisher import EposPublisher, LinkFlags
from saros_drake.hil.receiver import AlertPrinter, EposReceiver, LinkRules
from saros_drake.hil.record import LinkRecord
from saros_drake.hil.safety import SafetySupervisor
from saros_drake.hil.sender import SENDER_PRIORITY, ProcessSender
from saros_drake.hil.sockets import UdpReceiver, UdpSender, bind_udp, check_route, resolve_address


@dataclass
class HilLink:
    """The outside world of one HIL run: the sockets (the receiver may share
    the sender's), the resolved peer, the key, the link's status flags, the
    printer of the receiver's alerts and the record of every datagram."""

    sender: UdpSender
    receiver: UdpReceiver
    flags: LinkFlags
    #: The only sender accepted: (IPv4 address, port), port None = any.
    peer: tuple[str, int | None]
    key: bytes | None = None
    alerts: AlertPrinter = field(default_factory=AlertPrinter)
    #: Every datagram in and out (``saros replay`` reads it back).
    record: LinkRecord | None = None

    @classmethod
    def open(cls, config: SarosConfig, names: Mapping[str, str] | None = None) -> "HilLink":
        """The link ``config.hil`` describes, every address resolved and
        every socket bound on ``hil.interface`` before anything is sent.

        By default (``listen_address`` empty) target states are received on
        the socket chaser states are sent from, and only from exactly
        ``epos_address``.

        Args:
            names: how to name a field in an error (``{"epos_address":
                "--epos"}`` for a command-line option); ``hil.<field>``
                otherwise.

        Raises:
            ConfigError: naming the field (or option) and its value.
        """
        hil = config.hil
        names = {name: f"hil.{name}" for name in _LINK_FIELDS} | dict(names or {})

        def resolve(name: str, **kwargs):
            return resolve_address(getattr(hil, name), names[name], **kwargs)

        epos = resolve("epos_address")
        interface, port = resolve("interface", port_required=False)
        if port is not None:
            raise ConfigError(f"{names['interface']} = {hil.interface!r}: an interface has no port")
        peer = resolve("peer", port_required=False) if hil.peer else epos
        listen = resolve("listen_address", port_zero=True) if hil.listen_address else None
        key = None
        if hil.key_file:
            try:
                key = load_key(hil.key_file)
            except ValueError as error:
                raise ConfigError(f"{names['key_file']}: {error}") from None

        def bind(name: str, address) -> socket.socket:
            try:
                return bind_udp(address)
            except OSError as error:
                raise ConfigError(
                    f"{names[name]} = {getattr(hil, name)!r}: cannot bind "
                    f"({error.strerror or error})"
                ) from None

        send_socket = bind("interface", (interface, 0))
        try:
            check_route(interface, epos)
        except OSError as error:
            send_socket.close()
            raise ConfigError(
                f"{names['epos_address']} = {hil.epos_address!r} cannot be reached from "
                f"{names['interface']} = {hil.interface!r} ({error.strerror or error}); "
                "name the interface of the facility's network"
            ) from None
        try:
            receive_socket = bind("listen_address", listen) if listen else send_socket
        except ConfigError:
            send_socket.close()
            raise
        record = LinkRecord(cycles=math.floor(config.scenario.duration * hil.rate + 1e-9) + 2)
        sender = UdpSender(
            epos, sock=send_socket, signer=Signer(key) if key else None, record=record
        )
        if hil.sender == "process":
            # Started by the real-time loop, stopped by close().
            sender = ProcessSender(sender, key=key, period=1.0 / hil.rate, priority=SENDER_PRIORITY)
        return cls(
            sender=sender,
            receiver=UdpReceiver(
                sock=receive_socket,
                record=record,
                sync=sender.collect if isinstance(sender, ProcessSender) else None,
            ),
            flags=LinkFlags(),
            peer=peer,
            key=key,
            record=record,
        )

    def close(self) -> None:
        self.sender.close()  # a sender process is stopped first
        self.receiver.close()


#: The fields of HilConfig that HilLink.open reads.
_LINK_FIELDS = ("epos_address", "interface", "listen_address", "peer", "key_file")


@dataclass(frozen=True)
class HilSaros(Saros):
    """What :func:`add_hil_saros` put into the builder: a :class:`Saros`
    (the same systems and methods, so what runs a Saros runs this) whose
    ``inputs``/``outputs`` are the HIL diagram's, under the names of
    :func:`saros_drake.diagram.add_saros` (plus HIL outputs), and the link's
    systems."""

    receiver: EposReceiver
    supervisor: SafetySupervisor
    publisher: EposPublisher
    #: The facility's target as the arm gets it (the receiver's output,
    #: predicted with ``hil.target_prediction``), every log period: the
    #: scenario's log has the sequencer's target_position_W, which a HIL
    #: run with ``hil.target_source: facility`` does not use.
    target_logger: VectorLogSink | None = None


def add_hil_saros(
    builder: DiagramBuilder, config: SarosConfig, meshcat: Meshcat | None = None, *, link: HilLink
) -> HilSaros:
    """SAROS plus the EPOS publisher, receiver and safety supervisor.

    The requested commands (the returned ``inputs``) go through the safety
    supervisor, which holds the attitude and rests the arm while the
    facility's data is stale. With ``hil.target_source == "facility"`` the
    arm's target is the receiver's; the ``target_position_W`` input is then
    accepted and not used (a GNC diagram wires it the same way in both).
    """
    saros = add_saros(builder, config, meshcat)
    config = saros.config
    period = 1.0 / config.hil.rate
    receiver = builder.AddNamedSystem(
        "epos_receiver",
        EposReceiver(
            config.hil,
            link.receiver,
            initial_target_W=saros.handle_position_W,
            rules=LinkRules.from_config(config.hil, link.peer, link.key),
            alerts=link.alerts,
        ),
    )
    supervisor = builder.AddNamedSystem("safety", SafetySupervisor(period))
    publisher = builder.AddNamedSystem(
        "epos_publisher", EposPublisher(config.hil, link.sender, link.flags)
    )
    target_input = builder.AddNamedSystem("target_position_W_request", PassThrough(3))

    builder.Connect(receiver.GetOutputPort("stale"), supervisor.GetInputPort("stale"))
    builder.Connect(saros.outputs["attitude_angles"], supervisor.GetInputPort("attitude_angles"))
    for name in ("attitude_command", "satellite_control_enable", "robot_enable"):
        builder.Connect(supervisor.GetOutputPort(name), saros.inputs[name])
    if config.hil.target_source == "facility":
        builder.Connect(
            receiver.GetOutputPort("target_position_W"), saros.inputs["target_position_W"]
        )
    else:
        builder.Connect(target_input.get_output_port(), saros.inputs["target_position_W"])

    status = builder.AddNamedSystem("link_status", Adder(2, 1))
    builder.Connect(receiver.GetOutputPort("status"), status.get_input_port(0))
    builder.Connect(supervisor.GetOutputPort("status"), status.get_input_port(1))
    builder.Connect(saros.outputs["chaser_pose"], publisher.GetInputPort("X_WS"))
    builder.Connect(saros.outputs["satellite_angular_velocity"], publisher.GetInputPort("w_WS_S"))
    builder.Connect(
        supervisor.GetOutputPort("satellite_control_enable"),
        publisher.GetInputPort("satellite_control_enable"),
    )
    builder.Connect(
        supervisor.GetOutputPort("robot_enable"), publisher.GetInputPort("robot_enable")
    )
    builder.Connect(status.get_output_port(), publisher.GetInputPort("status"))

    inputs = {
        "attitude_command": supervisor.GetInputPort("attitude_command"),
        "attitude_feedforward_torque": saros.inputs["attitude_feedforward_torque"],
        "target_position_W": target_input.get_input_port(),
        "satellite_control_enable": supervisor.GetInputPort("satellite_control_enable"),
        "robot_enable": supervisor.GetInputPort("robot_enable"),
    }
    outputs = dict(saros.outputs)
    outputs.update(
        {
            "facility_target_position_W": receiver.GetOutputPort("target_position_W"),
            "target_age": receiver.GetOutputPort("target_age"),
            "target_stale": receiver.GetOutputPort("stale"),
            "safety_hold": supervisor.GetOutputPort("status"),
            "receiver_rejections": receiver.GetOutputPort("rejections"),
            "receiver_accepted": receiver.GetOutputPort("accepted"),
            "commanded_p_FS": publisher.GetOutputPort("commanded_p_FS"),
            "commanded_quaternion_FS": publisher.GetOutputPort("commanded_quaternion_FS"),
            "envelope_clamp_counts": publisher.GetOutputPort("clamp_counts"),
        }
    )
    assert tuple(inputs) == INPUT_NAMES and tuple(outputs)[: len(OUTPUT_NAMES)] == OUTPUT_NAMES
    target_logger = LogVectorOutput(
        receiver.GetOutputPort("target_position_W"), builder, config.scenario.log_period
    )
    target_logger.set_name("facility target log")
    # The Saros's own systems and handles, with the HIL diagram's ports.
    systems = {f.name: getattr(saros, f.name) for f in dataclasses.fields(Saros)}
    systems.update(inputs=inputs, outputs=outputs)
    return HilSaros(
        **systems,
        receiver=receiver,
        supervisor=supervisor,
        publisher=publisher,
        target_logger=target_logger,
    )


def make_hil_diagram(config: SarosConfig, link: HilLink, meshcat: Meshcat | None = None):
    """A Diagram exporting the simulation diagram's port names (and the HIL
    outputs); returns (diagram, HilSaros)."""
    builder = DiagramBuilder()
    hil = add_hil_saros(builder, config, meshcat, link=link)
    return build_exported(builder, hil.inputs, hil.outputs, "saros_hil"), hil
