#ifndef FACEDOME_PTY_LINK_H
#define FACEDOME_PTY_LINK_H

#include <stddef.h>

/* Opens a raw pseudo-terminal; returns the non-blocking master fd, or -1.
 * The slave's name goes to slave_name; link_path (may be NULL) becomes a
 * symlink to it.  The slave stays open here so that a host closing and
 * reopening the port never makes the master report a hangup. */
int pty_link_open(const char *link_path, char *slave_name, size_t name_len);

#endif
