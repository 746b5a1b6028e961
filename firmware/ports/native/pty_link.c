#include "pty_link.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

int pty_link_open(const char *link_path, char *slave_name, size_t name_len)
{
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0 ||
        ptsname_r(master, slave_name, name_len) != 0) {
        perror("facedome-fw: pseudo-terminal");
        return -1;
    }
    int slave = open(slave_name, O_RDWR | O_NOCTTY);
    struct termios tio;
    if (slave < 0 || tcgetattr(slave, &tio) != 0) {
        perror("facedome-fw: pty slave");
        return -1;
    }
    /* Raw: no echo, no line editing, no CR/LF translation, 8 bits. */
    cfmakeraw(&tio);
    if (tcsetattr(slave, TCSANOW, &tio) != 0) {
        perror("facedome-fw: raw mode");
        return -1;
    }
    /* The slave fd is deliberately never closed (see pty_link.h). */
    int flags = fcntl(master, F_GETFL);
    fcntl(master, F_SETFL, flags | O_NONBLOCK);
    if (link_path) {
        if (unlink(link_path) != 0 && errno != ENOENT) {
            perror("facedome-fw: removing old link");
            return -1;
        }
        if (symlink(slave_name, link_path) != 0) {
            perror("facedome-fw: creating link");
            return -1;
        }
    }
    return master;
}
