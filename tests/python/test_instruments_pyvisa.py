"""Clients nobody here wrote drive rfog's emulated signal generators: pymeasure's instrument
classes and plain pyvisa (pyvisa-py backend) over a raw SCPI socket and over VXI-11. What they set must read back
as the vendors' manuals document, with an empty error queue."""

import math

import pytest
import pyvisa
from pymeasure.instruments.agilent import Agilent33500
from pymeasure.instruments.rigol import DG800
from pymeasure.instruments.teledyne import TeledyneT3AFG

CONFIG = ["--config", "examples/paper.toml", "--engine", "fast"]


def socket_resource(address):
    host, port = address.rsplit(":", 1)
    return f"TCPIP0::{host}::{port}::SOCKET"


def start_sg(emulate, dialect):
    e = emulate(["sg", *CONFIG, "--listen", "127.0.0.1:0", "--dialect", dialect])
    return socket_resource(e.address("signal generator listening on"))


def open_raw(resource):
    rm = pyvisa.ResourceManager("@py")
    inst = rm.open_resource(resource, read_termination="\n", write_termination="\n")
    inst.timeout = 3000
    return inst


def test_pymeasure_agilent33500_sets_the_papers_ramp(emulate):
    gen = Agilent33500(
        start_sg(emulate, "keysight"),
        visa_library="@py",
        read_termination="\n",
        write_termination="\n",
    )
    gen.clear()
    gen.reset()
    gen.shape = "RAMP"
    gen.frequency = 8160
    gen.output_load = "INF"
    gen.amplitude_unit = "VPP"
    # pymeasure's default range is the 50 ohm one (10 Vpp); into high-Z the 33500B goes to 20.
    gen.amplitude_values = [10e-3, 20]
    gen.amplitude = 13.68
    gen.offset = 0
    gen.ramp_symmetry = 100
    gen.output = True
    assert gen.shape == "RAMP"
    assert gen.frequency == pytest.approx(8160)
    assert gen.amplitude == pytest.approx(13.68)
    assert gen.amplitude_unit == "VPP"
    assert float(gen.output_load) == pytest.approx(9.9e37)
    assert gen.ramp_symmetry == pytest.approx(100)
    assert gen.output is True
    assert gen.check_errors() == []
    assert "33522B" in gen.id
    gen.adapter.close()


def test_plain_pyvisa_long_forms_compound_messages_and_suffix_units(emulate):
    inst = open_raw(start_sg(emulate, "keysight"))
    inst.write("*RST;*CLS")
    inst.write(
        "SOURce1:FUNCtion RAMP;FUNCtion:RAMP:SYMMetry 100;:OUTPut1:LOAD INF;"
        ":SOURce1:VOLTage:UNIT VPP;:SOURce1:FREQuency 8.16 KHZ;:SOURce1:VOLTage 13.68"
    )
    inst.write("FREQ 8160;:VOLT:OFFS 0;:OUTP ON")
    answer = inst.query("FREQ?;VOLT?;:OUTP?;:FUNC?;:SYSTem:ERRor:NEXT?")
    freq, volt, outp, func, err = answer.split(";")
    assert float(freq) == 8160.0
    assert float(volt) == 13.68
    assert (outp, func) == ("1", "RAMP")
    assert err == '+0,"No error"'
    assert float(inst.query("FREQ? MAX")) == pytest.approx(200e3)
    assert inst.query("*OPC?") == "1"
    # An unknown header queues -113 and sets the command-error bit.
    inst.write("FREQuencies 8160")
    assert int(inst.query("*STB?")) & 0x04, "error queue not empty"
    assert inst.query("SYST:ERR?") == '-113,"Undefined header"'
    assert int(inst.query("*ESR?")) & 0x20
    assert inst.query("SYST:ERR?") == '+0,"No error"'
    # 20 Vpp into 50 ohm is more than the output gives: refused (clipped, -222).
    inst.write("OUTP:LOAD 50;:VOLT 20")
    assert inst.query("SYST:ERR?").startswith("-222,")
    assert float(inst.query("VOLT?")) == pytest.approx(10.0)
    inst.close()


def test_pymeasure_dg800_on_the_rigol_dialect(emulate):
    gen = DG800(
        start_sg(emulate, "rigol"),
        visa_library="@py",
        read_termination="\n",
        write_termination="\n",
    )
    gen.clear()
    ch = gen.channel_1
    ch.high_impedance = True
    ch.triangle = (8160, 13.68, 0, 0)  # :SOUR1:APPL:RAMP
    gen.write(":SOUR1:FUNC:RAMP:SYMM 100")
    ch.output_enabled = True
    # A DG800 answers :OUTP1:IMP? with 9.900000E+37 for high-Z, which pymeasure's
    # `high_impedance` getter (mapping only "INF") cannot read; its `load` documents 9.9e+37.
    assert gen.ask(":OUTP1:IMP?").strip() == "9.900000E+37"
    assert ch.load == pytest.approx(9.9e37)
    assert ch.shape == "RAMP"
    assert ch.frequency == pytest.approx(8160)
    assert ch.output_enabled is True
    raw = gen.ask(":SOUR1:APPL?").strip()
    assert raw == '"RAMP,8.160000E+03,1.368000E+01,0.000000E+00,0.000000E+00"'
    assert gen.check_errors() == []
    gen.adapter.close()


def test_pymeasure_t3afg_on_the_siglent_dialect(emulate):
    gen = TeledyneT3AFG(
        start_sg(emulate, "siglent"), visa_library="@py", write_termination="\n"
    )
    ch = gen.ch_1
    gen.write("C1:OUTP LOAD,HZ")
    ch.wavetype = "RAMP"
    ch.frequency = 8160
    gen.write("C1:BSWV AMP,13.68V,SYM,100")
    ch.offset = 0
    ch.output_enabled = True
    assert ch.wavetype == "RAMP"
    assert ch.frequency == pytest.approx(8160)
    assert ch.amplitude == pytest.approx(13.68)
    assert ch.max_output_amplitude == pytest.approx(20)
    assert ch.output_enabled is True
    raw = gen.ask("C1:BSWV?").strip()
    assert ",SYM,100" in raw and "LLEV,-6.84V" in raw
    assert gen.ask("C1:OUTP?").strip() == "C1:OUTP ON,LOAD,HZ,PLRT,NOR"
    assert gen.ask("SYST:ERR?").strip() == '0,"No error"'
    # Siglent's own parameter syntax takes suffix units too.
    gen.write("C1:BSWV FRQ,8.16KHZ")
    assert ch.frequency == pytest.approx(8160)
    assert not math.isnan(ch.offset)
    gen.adapter.close()


def port_free(port):
    import socket

    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def start_vxi11(emulate, dialect, portmapper):
    e = emulate(
        [
            "sg",
            *CONFIG,
            "--listen",
            "127.0.0.1:0",
            "--dialect",
            dialect,
            "--vxi11",
            "127.0.0.1:0",
            "--portmapper",
            portmapper,
        ],
        expect_lines=3,
    )
    return e.address("signal generator VXI-11 core channel on")


def drive_ramp_over(inst):
    inst.write("*CLS;*RST")
    inst.write("FUNC RAMP;:OUTP:LOAD INF;:VOLT:UNIT VPP;:FREQ 8.16 KHZ;:VOLT 13.68")
    inst.write("FUNC:RAMP:SYMM 100;:OUTP ON")
    assert float(inst.query("FREQ?")) == 8160.0
    assert float(inst.query("VOLT?")) == 13.68
    assert float(inst.query("OUTP:LOAD?")) == pytest.approx(9.9e37)
    assert inst.query("OUTP?;:FUNC?") == "1;RAMP"
    assert inst.query("SYST:ERR?") == '+0,"No error"'
    inst.write("NO:SUCH:HEADER")
    assert inst.query("SYST:ERR?") == '-113,"Undefined header"'


def test_pyvisa_vxi11_instr_through_the_portmapper_on_111(emulate):
    # pyvisa-py asks the portmapper on port 111, as on a real instrument; the tests run as
    # root, so the emulator can serve it there.
    if not port_free(111):
        pytest.skip("port 111 is taken (an rpcbind is running)")
    start_vxi11(emulate, "keysight", "127.0.0.1:111")
    rm = pyvisa.ResourceManager("@py")
    inst = rm.open_resource("TCPIP0::127.0.0.1::inst0::INSTR", read_termination="\n")
    inst.timeout = 3000
    assert "33522B" in inst.query("*IDN?")
    drive_ramp_over(inst)
    inst.clear()  # VXI-11 device_clear
    inst.close()


def open_vxi11_on_core_port(emulate):
    """A Keysight emulator's VXI-11 INSTR resource, opened by its core port (`HOST,PORT`)."""
    core = start_vxi11(emulate, "keysight", "127.0.0.1:0")
    host, port = core.rsplit(":", 1)
    rm = pyvisa.ResourceManager("@py")
    inst = rm.open_resource(f"TCPIP::{host},{port}::INSTR", read_termination="\n")
    inst.timeout = 3000
    return inst


def test_pyvisa_vxi11_instr_on_a_given_core_port(emulate):
    inst = open_vxi11_on_core_port(emulate)
    drive_ramp_over(inst)
    inst.close()


def test_pyvisa_vxi11_an_unread_reply_is_lost_with_query_interrupted(emulate):
    # IEEE 488.2: over VXI-11 the instrument holds its reply until it is read; a new query
    # discards it and queues -410, so the next read returns the second reply alone.
    inst = open_vxi11_on_core_port(emulate)
    inst.write("*IDN?")
    assert inst.query("VOLT:UNIT?") == "VPP"
    assert inst.query("SYST:ERR?") == '-410,"Query INTERRUPTED"'
    assert inst.query("SYST:ERR?") == '+0,"No error"'
    inst.close()


def test_pyvisa_vxi11_serial_poll_shows_a_waiting_reply_and_errors(emulate):
    # device_readstb is the status byte (IEEE 488.2 §11.2): MAV (bit 4) while a reply waits,
    # bit 2 while the error queue holds an error.
    inst = open_vxi11_on_core_port(emulate)
    inst.write("*CLS")
    assert inst.read_stb() == 0
    inst.write("*IDN?")
    assert inst.read_stb() & 0x10
    assert "33522B" in inst.read()
    assert inst.read_stb() & 0x10 == 0
    inst.write("NO:SUCH:HEADER")
    assert inst.read_stb() & 0x04
    assert inst.query("SYST:ERR?") == '-113,"Undefined header"'
    assert inst.read_stb() == 0
    inst.close()


def test_pymeasure_agilent33500_over_vxi11(emulate):
    core = start_vxi11(emulate, "keysight", "127.0.0.1:0")
    host, port = core.rsplit(":", 1)
    gen = Agilent33500(
        f"TCPIP::{host},{port}::inst0::INSTR", visa_library="@py", read_termination="\n"
    )
    gen.shape = "RAMP"
    gen.output_load = "INF"
    gen.amplitude_values = [10e-3, 20]
    gen.amplitude = 13.68
    gen.frequency = 8160
    gen.output = True
    assert (gen.shape, gen.output) == ("RAMP", True)
    assert gen.amplitude == pytest.approx(13.68)
    assert gen.check_errors() == []
    gen.adapter.close()
