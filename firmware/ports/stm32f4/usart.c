/* USART1, the host link: RX by interrupt into a ring (at 1 Mbaud a byte
 * comes every 10 us, faster than a long fw_poll pass), TX from a ring that
 * the main loop moves into the data register while TXE is set, so sending
 * a report never blocks the sequencer.  A full TX ring drops, as hal.h
 * allows: commands are retransmitted and reports carry their step. */
#include "board.h"
#include "regs.h"

#define RX_SIZE 256u
#define TX_SIZE 1024u

static volatile uint8_t rx_buf[RX_SIZE];
static volatile uint32_t rx_head, rx_tail;
static uint8_t tx_buf[TX_SIZE];
static uint32_t tx_head, tx_tail;

void usart_init(void)
{
    RCC_AHB1ENR |= 1u << PA;
    RCC_APB2ENR |= 1u << 4;                  /* USART1EN */
    /* PA9 TX, PA10 RX: alternate function 7. */
    GPIO_MODER(PA) = (GPIO_MODER(PA) & ~(0xfu << 18)) | (0xau << 18);
    GPIO_AFR(PA, 1) = (GPIO_AFR(PA, 1) & ~(0xffu << 4)) | (0x77u << 4);
    USART_BRR = 0x54u;                       /* 84 MHz / (16 x 5.25) = 1 Mbaud */
    USART_CR1 = (1u << 13) | (1u << 5) | (1u << 3) | (1u << 2);   /* UE RXNEIE TE RE */
    irq_enable(IRQ_USART1);
}

static void rx_take(void)
{
    uint32_t sr = USART_SR;
    if (sr & (USART_SR_RXNE | USART_SR_ORE)) {
        uint8_t c = (uint8_t)USART_DR;       /* also clears ORE */
        uint32_t next = (rx_head + 1u) % RX_SIZE;
        if (next != rx_tail) {               /* full: drop; the CRC rejects the frame */
            rx_buf[rx_head] = c;
            rx_head = next;
        }
    }
}

void USART1_IRQHandler(void)
{
    rx_take();
}

size_t usart_rx(uint8_t *out, size_t max)
{
    size_t n = 0;
    irq_off();
    rx_take();   /* also polled: works the same where the IRQ is not wired */
    irq_on();
    while (n < max && rx_tail != rx_head) {
        out[n++] = rx_buf[rx_tail];
        rx_tail = (rx_tail + 1u) % RX_SIZE;
    }
    return n;
}

void usart_tx_push(const uint8_t *data, size_t n)
{
    uint32_t used = (tx_head - tx_tail + TX_SIZE) % TX_SIZE;
    if (n >= TX_SIZE - used)
        return;   /* whole frames or nothing */
    for (size_t i = 0; i < n; i++) {
        tx_buf[tx_head] = data[i];
        tx_head = (tx_head + 1u) % TX_SIZE;
    }
    usart_tx_pump();
}

void usart_tx_pump(void)
{
    while (tx_tail != tx_head && (USART_SR & USART_SR_TXE)) {
        USART_DR = tx_buf[tx_tail];
        tx_tail = (tx_tail + 1u) % TX_SIZE;
    }
}

int usart_rx_pending(void)
{
    return rx_head != rx_tail || (USART_SR & USART_SR_RXNE) != 0;
}

int usart_tx_idle(void)
{
    return tx_tail == tx_head;
}
