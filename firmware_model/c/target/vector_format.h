/* The test-vector files the harness reads and writes (hil/firmware/vectors.py is the
 * host side). All integers little-endian.
 *
 * Input, TARGET_VECTORS_IN:
 *   "EMBV", u32 version (TARGET_VECTOR_VERSION), u32 n_cycles,
 *   then per cycle: u8 n_rx, n_rx frames.
 * Output, TARGET_VECTORS_OUT:
 *   "EMBO", u32 version, u32 n_cycles,
 *   then per cycle: u8 n_tx, n_tx frames (what ecu_step sent),
 *   then "STCK", u32 stack peak in bytes (below the stack pointer at the call of
 *   ecu_step, over all calls), u32 number of ecu_step calls.
 * Frame: u32 id, u8 dlc, 8 data bytes (those past dlc are 0 in the input; the output
 * carries the 8 bytes ecu_step left in its tx frame).
 */
#ifndef TARGET_VECTOR_FORMAT_H
#define TARGET_VECTOR_FORMAT_H

#define TARGET_VECTORS_IN "vectors.in"
#define TARGET_VECTORS_OUT "vectors.out"
#define TARGET_VECTOR_VERSION 1u
#define TARGET_FRAME_BYTES 13u
#define TARGET_MAX_RX_FRAMES 64u
#define TARGET_MAX_CAN_ID 0x7FFu
#define TARGET_MAX_DLC 8u

/* harness exit codes (QEMU's exit status) */
#define TARGET_EXIT_OK 0u
#define TARGET_EXIT_NO_INPUT 11u
#define TARGET_EXIT_NO_OUTPUT 12u
#define TARGET_EXIT_BAD_VECTORS 13u
#define TARGET_EXIT_INIT_FAILED 14u
#define TARGET_EXIT_TOO_MANY_TX 15u
#define TARGET_EXIT_WRITE_FAILED 16u

#endif
