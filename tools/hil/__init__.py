"""tclf-hil: the hardware-in-the-loop bench runner (scenario files, fault injection, verdicts
judged from the bus alone). Entry point: tools/tclf-hil; usage: tools/hil/README.md."""
