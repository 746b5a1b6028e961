/* SLCAN lines, each ended by '\r':
 *   S<n> s<btr>  bit rate (accepted, meaningless on a pty)
 *   O L C        open, listen-only, close
 *   V v N F Z    version, serial, status flags, timestamps
 *   tIIILDD..    standard frame: id IIII hex, length L, data
 * Answers: '\r' for OK, '\a' for an error, 'z\r' after a sent frame.
 * Frames with id FW_CAN_ID_HOST carry host frames in cantp segments;
 * the firmware answers with id FW_CAN_ID_MCU (see core/cantp.h). */
#include "slcan.h"

#include <string.h>
#include <unistd.h>

#include "cantp.h"
#include "fw.h"
#include "hal.h"
#include "hal_native.h"
#include "proto_gen.h"

static int fd = -1;
static int open_;
static char line[64];
static size_t n_line;
static struct cantp_rx rx;

void slcan_init(int slcan_fd)
{
    fd = slcan_fd;
    open_ = 0;
    n_line = 0;
    cantp_rx_init(&rx);
    hal_native_slcan_fd(fd);
}

static void reply(const char *s)
{
    size_t n = strlen(s);
    if (write(fd, s, n) != (ssize_t)n)
        return;  /* host gone: nothing to tell it */
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    return -1;
}

static int parse_hex(const char *s, size_t digits, unsigned *out)
{
    unsigned v = 0;
    for (size_t i = 0; i < digits; i++) {
        int h = hexval(s[i]);
        if (h < 0)
            return -1;
        v = (v << 4) | (unsigned)h;
    }
    *out = v;
    return 0;
}

static void frame_in(void)
{
    unsigned id, dlc, byte;
    uint8_t data[8];
    if (n_line < 5 || parse_hex(line + 1, 3, &id) || parse_hex(line + 4, 1, &dlc) || dlc > 8 ||
        n_line != 5 + 2 * dlc) {
        reply("\a");
        return;
    }
    for (unsigned i = 0; i < dlc; i++) {
        if (parse_hex(line + 5 + 2 * i, 2, &byte)) {
            reply("\a");
            return;
        }
        data[i] = (uint8_t)byte;
    }
    reply(open_ ? "z\r" : "\a");
    if (!open_ || id != FW_CAN_ID_HOST)
        return;   /* another node's frame: not for us */
    size_t len = cantp_rx_segment(&rx, data, (uint8_t)dlc);
    if (len) {
        hal_native_route(LINK_SLCAN);
        fw_poll();
        fw_rx(hal_native_real_us(), rx.buf, len);
    }
}

static void command(void)
{
    if (n_line == 0) {
        reply("\r");
        return;
    }
    switch (line[0]) {
    case 'S': case 's': case 'Z': case 'W': case 'M': case 'm': reply("\r"); break;
    case 'O': case 'L': open_ = 1; reply("\r"); break;
    case 'C': open_ = 0; reply("\r"); break;
    case 'V': reply("V1013\r"); break;
    case 'v': reply("v1013\r"); break;
    case 'N': reply("NFD01\r"); break;
    case 'F': reply("F00\r"); break;
    case 't': frame_in(); break;
    default: reply("\a");  /* extended, remote and FD frames are not used */
    }
}

void slcan_feed(const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        char c = (char)data[i];
        if (c == '\r' || c == '\n') {
            if (c == '\r' || n_line)
                command();
            n_line = 0;
        } else if (n_line < sizeof(line)) {
            line[n_line++] = c;
        } else {
            n_line = sizeof(line) + 1;   /* overlong: rejected at its end */
        }
    }
}
