"""The ECU firmware (firmware_model/c/) on a Cortex-M4: built with arm-none-eabi-gcc, run
on QEMU's mps2-an386 and measured.

* :mod:`.toolchain` finds the cross compiler, binutils and QEMU (one line names what is
  missing);
* :mod:`.build`     cross-compiles the firmware and the harness (firmware_model/c/target/)
  with the strict flags, into the harness, the probe and the size image;
* :mod:`.size`      flash and RAM of the size image, from its section headers;
* :mod:`.stack`     worst-case stack per call path, from the .su and .ci files;
* :mod:`.vectors`   the binary test-vector files the harness reads and writes;
* :mod:`.qemu`      runs an image on QEMU, bounded by a timeout, and counts the
                    instructions of each call of a chosen call site exactly;
* :mod:`.target`    test vectors through the emulated M4, compared frame by frame.

Which logged frames make a cycle's inputs is the replay's business (hil.replay); this
package takes the cycles as given, so it sits below the replay.
"""
